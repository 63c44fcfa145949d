mod ipc;
mod serde_json_roundtrip;
mod layout;
