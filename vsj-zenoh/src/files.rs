//! Checks, before a Zenoh session opens, that every file its config names can be read: the TLS
//! certificates and keys, and the user/password dictionary (README, "Security").
//!
//! Zenoh's own errors do not say which file is missing, and a client whose certificate is missing
//! fails only later, as "Unable to connect to any of [...]. Timeout!". This module opens the files
//! and nothing more: it does not parse certificates or check passwords; Zenoh does that.

use anyhow::{anyhow, Result};
use std::path::Path;

/// The config keys whose values are paths of files that Zenoh reads.
pub const FILE_KEYS: [&str; 6] = [
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/connect_certificate",
    "transport/link/tls/connect_private_key",
    "transport/auth/usrpwd/dictionary_file",
];

/// Fails with the config file, the key and the path of the first named file that cannot be opened.
/// Zenoh resolves a relative path against the working directory, so it is checked there too.
pub fn check_files(config: &zenoh::Config, source: &Path) -> Result<()> {
    for key in FILE_KEYS {
        let Some(path) = config
            .get_json(key)
            .ok()
            .and_then(|json| serde_json::from_str::<Option<String>>(&json).ok())
            .flatten()
        else {
            continue;
        };
        if let Err(e) = std::fs::File::open(&path) {
            let place = if Path::new(&path).is_relative() {
                let cwd = std::env::current_dir()
                    .map(|d| d.display().to_string())
                    .unwrap_or_else(|_| "?".into());
                format!(" (a relative path: Zenoh resolves it against the working directory {cwd})")
            } else {
                String::new()
            };
            return Err(anyhow!(
                "Zenoh config {}: {key} = {path:?} cannot be read: {e}{place}",
                source.display()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_file_is_named_with_its_key_and_a_present_one_passes() {
        let dir = std::env::temp_dir().join(format!("vsj-zenoh-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let present = dir.join("ca.pem");
        std::fs::write(&present, "not parsed here").unwrap();
        let mut config = zenoh::Config::default();
        config
            .insert_json5(
                "transport/link/tls/root_ca_certificate",
                &serde_json::to_string(&present).unwrap(),
            )
            .unwrap();
        check_files(&config, Path::new("test.json5")).unwrap();
        config
            .insert_json5(
                "transport/auth/usrpwd/dictionary_file",
                "\"no/such/usrpwd.txt\"",
            )
            .unwrap();
        let message = check_files(&config, Path::new("test.json5"))
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("test.json5")
                && message.contains("transport/auth/usrpwd/dictionary_file")
                && message.contains("no/such/usrpwd.txt")
                && message.contains("working directory"),
            "{message}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
