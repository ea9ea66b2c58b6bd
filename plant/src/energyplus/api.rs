//! The EnergyPlus C API (`libenergyplusapi.so`), loaded at run time.
//!
//! This is the only module of vavswarm with `unsafe` code. Every function pointer is resolved
//! once from the library and kept with it; the library is never unloaded (EnergyPlus keeps
//! global state), so the pointers stay valid for the life of the process. The safe wrappers
//! below take care of C strings and of freeing what EnergyPlus allocates, and the simulation
//! state is owned by [`State`], so no raw pointer reaches safe code.
// The workspace denies `unsafe_code`; calling a C library loaded at run time cannot be done
// without it, so it is allowed here, in the binding alone, and each block says why it holds.
#![allow(unsafe_code)]
// The function table keeps the C names of the headers, so each can be found there.
#![allow(non_snake_case)]

use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use super::EnergyPlusError;

/// An opaque `EnergyPlusState`, as the C functions take it.
type StatePtr = *mut c_void;

/// The state EnergyPlus passes to a step callback. Opaque: safe code can neither read nor make
/// one, so the callbacks reach the run through its [`State`] (the same state: EnergyPlus calls
/// back the state the callbacks were registered on).
#[repr(transparent)]
pub struct CallbackState(StatePtr);

/// A message EnergyPlus passes to a console or error callback: a C string that lives for the
/// call only, which the lifetime holds it to (a callback cannot keep it).
#[repr(transparent)]
pub struct Message<'call>(*const c_char, PhantomData<&'call c_char>);

impl Message<'_> {
    /// The message's text (lossy UTF-8).
    pub fn text(&self) -> String {
        // SAFETY: EnergyPlus passes NULL or a NUL-terminated string valid during the callback,
        // and a `Message` cannot outlive the callback it was passed to.
        unsafe { copy_c_str(self.0) }
    }
}

/// A callback EnergyPlus calls with its state (no user data: context lives in a thread-local).
pub type StateCallback = extern "C" fn(CallbackState);
/// A callback for lines EnergyPlus would print on the console.
pub type MessageCallback = for<'call> extern "C" fn(Message<'call>);
/// A callback for error-file messages, with their severity (0 continue .. 4 fatal).
pub type ErrorCallback = for<'call> extern "C" fn(c_int, Message<'call>);

/// One entry of `getAPIData`, as laid out in `datatransfer.h`.
#[repr(C)]
struct ApiDataEntry {
    what: *mut c_char,
    name: *mut c_char,
    key: *mut c_char,
    kind: *mut c_char,
    unit: *mut c_char,
}

/// An exchange point EnergyPlus offers in the running model (what, name, key, type).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiDataPoint {
    /// "Actuator", "OutputVariable", "OutputMeter", "InternalVariable", ...
    pub what: String,
    /// The point's name, e.g. "Zone Temperature Control".
    pub name: String,
    /// The instance, e.g. a zone name (empty for meters).
    pub key: String,
    /// The control type of an actuator, e.g. "Heating Setpoint".
    pub kind: String,
}

macro_rules! api_table {
    ($( $field:ident : fn($($arg:ty),*) $(-> $ret:ty)? ;)*) => {
        /// The resolved C functions of one loaded `libenergyplusapi`.
        #[allow(non_snake_case)]
        pub struct Api {
            _lib: libloading::Library,
            dir: PathBuf,
            $( $field: unsafe extern "C" fn($($arg),*) $(-> $ret)?, )*
        }

        impl Api {
            fn resolve(lib: libloading::Library, dir: PathBuf) -> Result<Self, EnergyPlusError> {
                // SAFETY: each symbol is declared with the signature of the 25.2 headers
                // (`api/*.h`); the version is checked by the caller before any other call.
                unsafe {
                    $(
                        let $field = *lib
                            .get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(
                                concat!(stringify!($field), "\0").as_bytes(),
                            )
                            .map_err(|e| EnergyPlusError::Load {
                                path: dir.clone(),
                                reason: format!("symbol {} missing: {e}", stringify!($field)),
                            })?;
                    )*
                    Ok(Api { _lib: lib, dir, $($field,)* })
                }
            }
        }
    };
}

api_table! {
    energyPlusVersion: fn() -> *const c_char;
    stateNew: fn() -> StatePtr;
    stateDelete: fn(StatePtr);
    energyplus: fn(StatePtr, c_int, *const *const c_char) -> c_int;
    stopSimulation: fn(StatePtr);
    setConsoleOutputState: fn(StatePtr, c_int);
    setEnergyPlusRootDirectory: fn(StatePtr, *const c_char);
    registerStdOutCallback: fn(StatePtr, MessageCallback);
    registerErrorCallback: fn(StatePtr, ErrorCallback);
    callbackBeginNewEnvironment: fn(StatePtr, StateCallback);
    callbackBeginZoneTimeStepAfterInitHeatBalance: fn(StatePtr, StateCallback);
    callbackEndOfZoneTimeStepAfterZoneReporting: fn(StatePtr, StateCallback);
    apiDataFullyReady: fn(StatePtr) -> c_int;
    warmupFlag: fn(StatePtr) -> c_int;
    kindOfSim: fn(StatePtr) -> c_int;
    requestVariable: fn(StatePtr, *const c_char, *const c_char);
    getVariableHandle: fn(StatePtr, *const c_char, *const c_char) -> c_int;
    getVariableValue: fn(StatePtr, c_int) -> f64;
    getMeterHandle: fn(StatePtr, *const c_char) -> c_int;
    getMeterValue: fn(StatePtr, c_int) -> f64;
    getActuatorHandle: fn(StatePtr, *const c_char, *const c_char, *const c_char) -> c_int;
    setActuatorValue: fn(StatePtr, c_int, f64);
    resetActuator: fn(StatePtr, c_int);
    getInternalVariableHandle: fn(StatePtr, *const c_char, *const c_char) -> c_int;
    getInternalVariableValue: fn(StatePtr, c_int) -> f64;
    getObjectNames: fn(StatePtr, *const c_char, *mut c_uint) -> *mut *mut c_char;
    freeObjectNames: fn(*mut *mut c_char, c_uint);
    getAPIData: fn(StatePtr, *mut c_uint) -> *mut ApiDataEntry;
    freeAPIData: fn(*const ApiDataEntry, c_uint);
    month: fn(StatePtr) -> c_int;
    dayOfMonth: fn(StatePtr) -> c_int;
    dayOfWeek: fn(StatePtr) -> c_int;
    dayOfYear: fn(StatePtr) -> c_int;
    hour: fn(StatePtr) -> c_int;
    zoneTimeStepNum: fn(StatePtr) -> c_int;
    holidayIndex: fn(StatePtr) -> c_int;
    numTimeStepsInHour: fn(StatePtr) -> c_int;
}

/// Libraries loaded so far, by folder: loading twice would give two copies of EnergyPlus's
/// process-wide data.
static LOADED: OnceLock<Mutex<HashMap<PathBuf, Arc<Api>>>> = OnceLock::new();

fn c_string(text: &str) -> CString {
    // EnergyPlus names never hold NUL; a NUL would only truncate a name that cannot match.
    CString::new(text.replace('\0', "")).unwrap_or_default()
}

/// Copies a C string EnergyPlus owns (NULL gives "").
///
/// # Safety
/// `ptr` is NULL or points to a NUL-terminated string that lives for the call.
unsafe fn copy_c_str(ptr: *const c_char) -> String {
    if ptr.is_null() {
        return String::new();
    }
    // SAFETY: non-NULL and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(ptr) }
        .to_string_lossy()
        .into_owned()
}

impl Api {
    /// Loads `libenergyplusapi` from an EnergyPlus folder (once per process and folder) and
    /// checks that it is version 25.2.
    pub fn load(dir: &Path) -> Result<Arc<Api>, EnergyPlusError> {
        let dir = dir.canonicalize().map_err(|e| EnergyPlusError::Load {
            path: dir.to_path_buf(),
            reason: e.to_string(),
        })?;
        let mut loaded = LOADED
            .get_or_init(|| Mutex::new(HashMap::new()))
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(api) = loaded.get(&dir) {
            return Ok(api.clone());
        }
        let path = dir.join(super::locate::LIBRARY_NAME);
        // SAFETY: loading runs the library's initialisers; this is the official EnergyPlus
        // build, whose initialisers only set up its own globals.
        let lib =
            unsafe { libloading::Library::new(&path) }.map_err(|e| EnergyPlusError::Load {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        let api = Arc::new(Api::resolve(lib, dir.clone())?);
        let version = api.version();
        if !version.starts_with(&format!("{}.", super::locate::REQUIRED_VERSION)) {
            return Err(EnergyPlusError::WrongVersion {
                path: dir,
                found: version,
            });
        }
        loaded.insert(dir, api.clone());
        Ok(api)
    }

    /// The folder the library came from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The engine's version, e.g. "25.2.0-cf7368216c".
    pub fn version(&self) -> String {
        // SAFETY: returns a static NUL-terminated string.
        let full = unsafe { copy_c_str((self.energyPlusVersion)()) };
        // It reads "EnergyPlus, Version 25.2.0-cf7368216c".
        match full.rsplit_once("Version ") {
            Some((_, version)) => version.trim().to_string(),
            None => full,
        }
    }
}

/// One EnergyPlus simulation state: made by `stateNew`, freed by `stateDelete` when dropped,
/// and the way every call that needs a state reaches the library.
///
/// Not `Send` (nor `Sync`): EnergyPlus documents no thread safety for a state, and a run's
/// callbacks find their context in a thread-local of the thread that runs it, so the state
/// stays on the thread that made it. Nothing needs to move one: a run makes its state on its
/// own thread.
pub struct State {
    api: Arc<Api>,
    ptr: StatePtr,
}

impl State {
    /// A new, empty simulation state of `api`'s library.
    pub fn new(api: Arc<Api>) -> State {
        // SAFETY: no preconditions.
        let ptr = unsafe { (api.stateNew)() };
        State { api, ptr }
    }

    /// Runs EnergyPlus with command-line arguments (without the program name); returns its
    /// exit code (0 success, 1 failure).
    pub fn run(&self, args: &[String]) -> i32 {
        let owned: Vec<CString> = std::iter::once("energyplus")
            .chain(args.iter().map(String::as_str))
            .map(c_string)
            .collect();
        let argv: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: the state is live; argv holds argc valid NUL-terminated strings that outlive
        // the call.
        unsafe { (self.api.energyplus)(self.ptr, argv.len() as c_int, argv.as_ptr()) }
    }

    /// Asks a running simulation to stop at the end of the current time step.
    pub fn stop(&self) {
        // SAFETY: the state is live until dropped; safe to call from inside a callback.
        unsafe { (self.api.stopSimulation)(self.ptr) }
    }

    /// Turns EnergyPlus's own console printing on or off.
    pub fn set_console_output(&self, on: bool) {
        // SAFETY: the state is live until dropped.
        unsafe { (self.api.setConsoleOutputState)(self.ptr, on as c_int) }
    }

    /// Tells EnergyPlus where its install is (for ExpandObjects and data sets).
    pub fn set_root_directory(&self, dir: &Path) {
        let dir = c_string(&dir.display().to_string());
        // SAFETY: the state is live; EnergyPlus copies the string.
        unsafe { (self.api.setEnergyPlusRootDirectory)(self.ptr, dir.as_ptr()) }
    }

    /// Registers the console-line and error-message callbacks.
    pub fn register_messages(&self, stdout: MessageCallback, error: ErrorCallback) {
        // SAFETY: the state is live; the callbacks are `extern "C"` functions that catch every
        // panic, and take their arguments as the C API passes them.
        unsafe {
            (self.api.registerStdOutCallback)(self.ptr, stdout);
            (self.api.registerErrorCallback)(self.ptr, error);
        }
    }

    /// Registers the callbacks vavswarm drives the run with: at each new environment, and at
    /// the beginning and the end of each zone time step.
    pub fn register_step_callbacks(
        &self,
        environment: StateCallback,
        begin: StateCallback,
        end: StateCallback,
    ) {
        // SAFETY: as above.
        unsafe {
            (self.api.callbackBeginNewEnvironment)(self.ptr, environment);
            (self.api.callbackBeginZoneTimeStepAfterInitHeatBalance)(self.ptr, begin);
            (self.api.callbackEndOfZoneTimeStepAfterZoneReporting)(self.ptr, end);
        }
    }

    /// Whether variable, meter and actuator data may be read.
    pub fn data_ready(&self) -> bool {
        // SAFETY: the state is live; a plain getter.
        unsafe { (self.api.apiDataFullyReady)(self.ptr) != 0 }
    }

    /// Whether the current day is a warm-up day.
    pub fn warming_up(&self) -> bool {
        // SAFETY: the state is live; a plain getter.
        unsafe { (self.api.warmupFlag)(self.ptr) != 0 }
    }

    /// The kind of environment: 1 design day, 2 design run period, 3 weather-file run period,
    /// 4/5 HVAC-sizing periods, 6 weather processing.
    pub fn kind_of_sim(&self) -> i32 {
        // SAFETY: the state is live; a plain getter.
        unsafe { (self.api.kindOfSim)(self.ptr) }
    }

    /// Marks an output variable as used before the run starts.
    pub fn request_variable(&self, name: &str, key: &str) {
        // EnergyPlus matches requests against its upper-cased names and keys.
        let (name, key) = (
            c_string(&name.to_uppercase()),
            c_string(&key.to_uppercase()),
        );
        // SAFETY: the state is live; both strings outlive the call; EnergyPlus copies them.
        unsafe { (self.api.requestVariable)(self.ptr, name.as_ptr(), key.as_ptr()) }
    }

    /// Handle of an output variable, or -1.
    pub fn variable_handle(&self, name: &str, key: &str) -> i32 {
        let (name, key) = (c_string(name), c_string(key));
        // SAFETY: the state is live; the strings outlive the call.
        unsafe { (self.api.getVariableHandle)(self.ptr, name.as_ptr(), key.as_ptr()) }
    }

    /// Current value of an output variable.
    pub fn variable(&self, handle: i32) -> f64 {
        // SAFETY: the state is live; EnergyPlus checks the handle's range (a bad one is reported
        // as an error, never dereferenced).
        unsafe { (self.api.getVariableValue)(self.ptr, handle) }
    }

    /// Handle of a meter, or -1.
    pub fn meter_handle(&self, name: &str) -> i32 {
        let name = c_string(name);
        // SAFETY: the state is live; the string outlives the call.
        unsafe { (self.api.getMeterHandle)(self.ptr, name.as_ptr()) }
    }

    /// Value of a meter for the current zone time step, in J.
    pub fn meter(&self, handle: i32) -> f64 {
        // SAFETY: the state is live; EnergyPlus checks the handle's range (a bad one is reported
        // as an error, never dereferenced).
        unsafe { (self.api.getMeterValue)(self.ptr, handle) }
    }

    /// Handle of an actuator, or -1.
    pub fn actuator_handle(&self, component: &str, control: &str, key: &str) -> i32 {
        let (c, t, k) = (c_string(component), c_string(control), c_string(key));
        // SAFETY: the state is live; the strings outlive the call.
        unsafe { (self.api.getActuatorHandle)(self.ptr, c.as_ptr(), t.as_ptr(), k.as_ptr()) }
    }

    /// Overrides an actuator until it is reset.
    pub fn set_actuator(&self, handle: i32, value: f64) {
        // SAFETY: the state is live; EnergyPlus checks the handle's range (a bad one is reported
        // as an error, never dereferenced).
        unsafe { (self.api.setActuatorValue)(self.ptr, handle, value) }
    }

    /// Hands an actuator back to the model's own control.
    pub fn reset_actuator(&self, handle: i32) {
        // SAFETY: the state is live; EnergyPlus checks the handle's range (a bad one is reported
        // as an error, never dereferenced).
        unsafe { (self.api.resetActuator)(self.ptr, handle) }
    }

    /// Handle of an internal variable (e.g. "Zone Floor Area"), or -1.
    pub fn internal_variable_handle(&self, name: &str, key: &str) -> i32 {
        let (name, key) = (c_string(name), c_string(key));
        // SAFETY: the state is live; the strings outlive the call.
        unsafe { (self.api.getInternalVariableHandle)(self.ptr, name.as_ptr(), key.as_ptr()) }
    }

    /// Value of an internal variable.
    pub fn internal_variable(&self, handle: i32) -> f64 {
        // SAFETY: the state is live; EnergyPlus checks the handle's range (a bad one is reported
        // as an error, never dereferenced).
        unsafe { (self.api.getInternalVariableValue)(self.ptr, handle) }
    }

    /// Names of all input objects of one type, e.g. "Zone".
    pub fn object_names(&self, object_type: &str) -> Vec<String> {
        let kind = c_string(object_type);
        let mut size: c_uint = 0;
        // SAFETY: the state is live; EnergyPlus returns an array of `size` strings that we free
        // below, after copying them.
        unsafe {
            let names = (self.api.getObjectNames)(self.ptr, kind.as_ptr(), &mut size);
            if names.is_null() {
                return Vec::new();
            }
            let out = (0..size as usize)
                .map(|i| copy_c_str(*names.add(i)))
                .collect();
            (self.api.freeObjectNames)(names, size);
            out
        }
    }

    /// Every exchange point the running model offers (the structured `listAllAPIDataCSV`).
    pub fn api_data(&self) -> Vec<ApiDataPoint> {
        let mut size: c_uint = 0;
        // SAFETY: the state is live; EnergyPlus returns an array of `size` entries that we free
        // below, after copying them.
        unsafe {
            let data = (self.api.getAPIData)(self.ptr, &mut size);
            if data.is_null() {
                return Vec::new();
            }
            let out = (0..size as usize)
                .map(|i| {
                    let e = &*data.add(i);
                    ApiDataPoint {
                        what: copy_c_str(e.what),
                        name: copy_c_str(e.name),
                        key: copy_c_str(e.key),
                        kind: copy_c_str(e.kind),
                    }
                })
                .collect();
            (self.api.freeAPIData)(data, size);
            out
        }
    }

    /// The simulation calendar and clock at the current time step.
    pub fn clock(&self) -> Clock {
        // SAFETY: the state is live; plain integer getters.
        unsafe {
            Clock {
                month: (self.api.month)(self.ptr) as u8,
                day: (self.api.dayOfMonth)(self.ptr) as u8,
                day_of_week: (self.api.dayOfWeek)(self.ptr) as u8,
                day_of_year: (self.api.dayOfYear)(self.ptr) as u16,
                hour: (self.api.hour)(self.ptr) as u8,
                step_in_hour: (self.api.zoneTimeStepNum)(self.ptr) as u32,
                holiday: (self.api.holidayIndex)(self.ptr) as u8,
                steps_per_hour: (self.api.numTimeStepsInHour)(self.ptr) as u32,
            }
        }
    }
}

impl Drop for State {
    fn drop(&mut self) {
        // SAFETY: the pointer came from `stateNew` and is not used after this; a run drops its
        // state only once `energyplus()` has returned and no callback can reach it.
        unsafe { (self.api.stateDelete)(self.ptr) }
    }
}

/// The raw calendar EnergyPlus reports at a time step.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    pub month: u8,
    pub day: u8,
    /// 1 Sunday .. 7 Saturday.
    pub day_of_week: u8,
    pub day_of_year: u16,
    /// Hour of day 0..23 at the start of the step.
    pub hour: u8,
    /// Which step of the hour this is, 1..=steps_per_hour. (`minutes()` is derived from a
    /// floating-point clock and was seen a minute off; this count is exact.)
    pub step_in_hour: u32,
    /// 0 for a regular day, else the holiday type index.
    pub holiday: u8,
    pub steps_per_hour: u32,
}
