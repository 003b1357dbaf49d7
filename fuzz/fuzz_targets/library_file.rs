//! Any bytes as a library file (the JSON `ImportLibrary` takes): the loader
//! must answer Ok or Err, never panic; a library it accepts must load again
//! from its own export.
#![no_main]

use libfuzzer_sys::fuzz_target;
use swoop_core::library::Library;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(library) = Library::from_json(text, "fuzz") {
        let again = Library::from_json(&library.to_json(), "fuzz round trip").expect("an exported library re-loads");
        assert_eq!(again.primitive_count(), library.primitive_count());
    }
});
