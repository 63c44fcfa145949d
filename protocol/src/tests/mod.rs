mod ipc;
mod layout;
mod serde_json_roundtrip;
