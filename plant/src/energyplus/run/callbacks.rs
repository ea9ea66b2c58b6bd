//! The C side of a run: the functions EnergyPlus calls back, and the thread-local context they
//! reach the run through.
//!
//! EnergyPlus calls back with nothing but its state, so the run's [`State`] and its
//! [`Callbacks`] live in a thread-local of the simulation thread for the length of
//! `energyplus()`. Every callback catches every panic: nothing unwinds into C++.

use std::cell::RefCell;
use std::ffi::c_int;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::rc::Rc;
use std::sync::{Mutex, MutexGuard};

use crate::energyplus::api::{CallbackState, Message, State};

/// What a run does at the two zone-time-step callbacks.
pub(super) trait Callbacks {
    /// At the beginning of a zone time step, after the heat balance is initialised.
    fn begin(&mut self, state: &State);
    /// At the end of a zone time step, after zone reporting.
    fn end(&mut self, state: &State);
    /// `begin` or `end` panicked (the panic was caught) with this message.
    fn panicked(&mut self, state: &State, message: String);
}

/// The run the callbacks of this thread serve.
struct Active {
    state: Rc<State>,
    callbacks: Rc<RefCell<dyn Callbacks>>,
}

thread_local! {
    static ACTIVE: RefCell<Option<Active>> = const { RefCell::new(None) };
    static SEVERE: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
    static STARTING: RefCell<Option<MutexGuard<'static, ()>>> = const { RefCell::new(None) };
}

/// Held by one run at a time from `energyplus()` until its first environment begins.
/// EnergyPlus's start-up (command-line parsing and input processing) is not safe to run on two
/// threads at once: concurrent starts were seen to throw C++ exceptions out of `energyplus()`.
static START_UP: Mutex<()> = Mutex::new(());

/// What [`run`] gives back once `energyplus()` has returned.
pub(super) struct Ran<C> {
    /// `energyplus()`'s exit code (0 success, 1 failure).
    pub exit: i32,
    /// The callbacks, with whatever they gathered.
    pub callbacks: C,
    /// The severe and fatal messages EnergyPlus reported through the error callback.
    pub severe: Vec<String>,
}

/// Registers the console and error-message callbacks on `state`.
pub(super) fn register_messages(state: &State) {
    state.register_messages(on_stdout, on_error);
}

/// Registers the environment and zone-time-step callbacks on `state`.
pub(super) fn register_steps(state: &State) {
    state.register_step_callbacks(on_new_environment, on_begin, on_end);
}

/// Runs EnergyPlus on `state` with `args` on the current thread, `callbacks` serving its
/// zone-time-step callbacks; the state is freed once the run has returned.
pub(super) fn run<C: Callbacks + 'static>(state: State, callbacks: C, args: &[String]) -> Ran<C> {
    SEVERE.with_borrow_mut(Vec::clear);
    let state = Rc::new(state);
    let callbacks = Rc::new(RefCell::new(callbacks));
    ACTIVE.with_borrow_mut(|active| {
        *active = Some(Active {
            state: state.clone(),
            callbacks: callbacks.clone(),
        })
    });
    let start_up = START_UP
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    STARTING.with_borrow_mut(|slot| *slot = Some(start_up));
    let exit = state.run(args);
    STARTING.with_borrow_mut(Option::take); // a run that failed before its first environment

    // No callback can reach the run any more: free the state (the last `Rc`), then collect.
    ACTIVE.with_borrow_mut(Option::take);
    drop(state);
    let severe = SEVERE.with_borrow_mut(std::mem::take);
    let callbacks = Rc::into_inner(callbacks)
        .expect("the thread-local held the only other reference, and it is cleared")
        .into_inner();
    Ran {
        exit,
        callbacks,
        severe,
    }
}

extern "C" fn on_new_environment(_state: CallbackState) {
    let _ = catch_unwind(|| STARTING.with_borrow_mut(Option::take));
}

extern "C" fn on_begin(_state: CallbackState) {
    guarded(|state, cb| cb.begin(state));
}

extern "C" fn on_end(_state: CallbackState) {
    guarded(|state, cb| cb.end(state));
}

extern "C" fn on_stdout(message: Message<'_>) {
    let _ = catch_unwind(|| tracing::trace!(target: "energyplus", "{}", message.text()));
}

extern "C" fn on_error(level: c_int, message: Message<'_>) {
    let _ = catch_unwind(|| {
        let text = message.text();
        if level >= 3 {
            tracing::debug!(target: "energyplus", "{text}");
            SEVERE.with_borrow_mut(|s| s.push(text));
        } else {
            tracing::trace!(target: "energyplus", "{text}");
        }
    });
}

/// Calls `f` with the active run, unless there is none or it is already in a callback.
fn with_active(f: impl FnOnce(&State, &mut dyn Callbacks)) {
    let Some((state, callbacks)) = ACTIVE.with(|active| {
        let active = active.try_borrow().ok()?;
        let a = active.as_ref()?;
        Some((a.state.clone(), a.callbacks.clone()))
    }) else {
        return;
    };
    if let Ok(mut cb) = callbacks.try_borrow_mut() {
        f(&state, &mut *cb);
    }
}

/// Runs a step callback, turning a panic into [`Callbacks::panicked`].
fn guarded(f: impl FnOnce(&State, &mut dyn Callbacks)) {
    let outcome = catch_unwind(AssertUnwindSafe(|| with_active(f)));
    if let Err(payload) = outcome {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let _ = catch_unwind(AssertUnwindSafe(|| {
            with_active(|state, cb| cb.panicked(state, message))
        }));
    }
}
