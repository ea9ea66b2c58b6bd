//! zenoh's optional user/password authentication (`transport/auth/usrpwd`), on top of TLS or
//! in its place on a trusted network.
//!
//! zenoh applies it to every link of a session, both ways: a node with a dictionary
//! refuses any session that does not present a user and password in it (a session with no
//! credentials at all included), and a node with credentials of its own presents them to
//! whoever it dials. So a host's router that dials another host's needs credentials in that
//! router's dictionary too. The password travels as an HMAC over a per-session challenge, not
//! in clear; without TLS the link itself is still unencrypted.

use std::path::{Path, PathBuf};

/// What went wrong setting up user/password authentication.
#[derive(Debug, thiserror::Error)]
pub enum UsrPwdError {
    #[error(
        "user {0:?} is not usable: use 1-64 letters, digits, '-', '_' or '.' (it is also the access control's subject)"
    )]
    BadUser(String),
    #[error(
        "the password of user {0:?} is not usable: it must be non-empty, one line, without leading or trailing spaces"
    )]
    BadPassword(String),
    #[error("user {0:?} is in the dictionary twice")]
    DuplicateUser(String),
    #[error("the path {0} is not UTF-8, which zenoh's configuration cannot hold: move the file")]
    NotUtf8(PathBuf),
    #[error("zenoh config {key}: {message}")]
    Config { key: String, message: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

fn check_user(user: &str) -> Result<(), UsrPwdError> {
    if vavswarm_proto::keys::valid_chunk(user) {
        Ok(())
    } else {
        Err(UsrPwdError::BadUser(user.to_string()))
    }
}

fn check_password(user: &str, password: &str) -> Result<(), UsrPwdError> {
    // zenoh reads its dictionary line by line and trims each password.
    if password.is_empty() || password.trim() != password || password.contains(['\n', '\r']) {
        Err(UsrPwdError::BadPassword(user.to_string()))
    } else {
        Ok(())
    }
}

fn set(config: &mut zenoh::Config, key: &str, value: &str) -> Result<(), UsrPwdError> {
    config
        .insert_json5(key, value)
        .map_err(|e| UsrPwdError::Config {
            key: key.to_string(),
            message: e.to_string(),
        })
}

/// Sets the user and password this session presents to the nodes it links to.
pub fn credentials(
    config: &mut zenoh::Config,
    user: &str,
    password: &str,
) -> Result<(), UsrPwdError> {
    check_user(user)?;
    check_password(user, password)?;
    let json = |text: &str| serde_json::Value::from(text).to_string();
    set(config, "transport/auth/usrpwd/user", &json(user))?;
    set(config, "transport/auth/usrpwd/password", &json(password))
}

/// Makes this session (a router) refuse every session whose user and password are not in
/// `dictionary` (a file written by `write_dictionary`).
pub fn require(config: &mut zenoh::Config, dictionary: &Path) -> Result<(), UsrPwdError> {
    let text = dictionary
        .to_str()
        .ok_or_else(|| UsrPwdError::NotUtf8(dictionary.to_path_buf()))?;
    set(
        config,
        "transport/auth/usrpwd/dictionary_file",
        &serde_json::Value::from(text).to_string(),
    )
}

/// Writes zenoh's dictionary of users and passwords (`user:password` lines), readable by
/// its owner only.
#[cfg(test)]
pub(crate) fn write_dictionary(path: &Path, entries: &[(&str, &str)]) -> Result<(), UsrPwdError> {
    use std::io::Write;
    use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
    let mut text = String::new();
    let mut seen = std::collections::BTreeSet::new();
    for (user, password) in entries {
        check_user(user)?;
        check_password(user, password)?;
        if !seen.insert(*user) {
            return Err(UsrPwdError::DuplicateUser(user.to_string()));
        }
        text.push_str(&format!("{user}:{password}\n"));
    }
    let write_err = |source| UsrPwdError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .map_err(write_err)?;
    file.set_permissions(std::fs::Permissions::from_mode(0o600))
        .map_err(write_err)?;
    file.write_all(text.as_bytes()).map_err(write_err)
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    #[test]
    fn a_dictionary_is_private_and_bad_entries_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("users.txt");
        write_dictionary(&path, &[("zone.ws1", "s3cret"), ("controller.gpu", "x:y")]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "zone.ws1:s3cret\ncontroller.gpu:x:y\n"
        );
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        for (entries, says) in [
            (vec![("a:b", "p")], "\"a:b\" is not usable"),
            (vec![("a", " p")], "password of user \"a\""),
            (vec![("a", "")], "password of user \"a\""),
            (vec![("a", "p"), ("a", "q")], "twice"),
        ] {
            let err = write_dictionary(&path, &entries).unwrap_err();
            assert!(err.to_string().contains(says), "{err}");
        }
        let mut config = zenoh::Config::default();
        require(&mut config, &path).unwrap();
        credentials(&mut config, "router.ws1", "pw").unwrap();
        assert_eq!(
            config.get_json("transport/auth/usrpwd/user").unwrap(),
            "\"router.ws1\""
        );
    }
}
