// `vge view` / `vge render --session` files: any text must parse or give an error, never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(s) = vge_session::Session::from_json(text, "fuzz.json")
    {
        // What parses must survive its own round trip.
        let back = vge_session::Session::from_json(&s.to_json(), "again.json").expect("round trip");
        assert_eq!(back.to_json(), s.to_json());
    }
});
