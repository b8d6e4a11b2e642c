//! `can-echo`: the baseline of the latency bench. Reads every frame and writes one back with
//! the identifier plus 0x300 and the same payload, nothing else: what any program on the bus
//! pays for the kernel's CAN stack and its system calls.
//!
//! `can-echo [IFACE [ID]]` (default `vcan0`): with `ID` (hex), only frames with that
//! identifier are answered (the others are read and dropped), as the daemon reads a sample's
//! frames and answers once per sample. Runs until killed.

use socketcan::{EmbeddedFrame as _, Frame as _, Id, Socket as _, StandardId};

fn main() -> std::process::ExitCode {
    let iface = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "vcan0".to_owned());
    let only = match std::env::args().nth(2).map(|id| {
        u32::from_str_radix(id.trim_start_matches("0x"), 16).map_err(|e| format!("ID {id}: {e}"))
    }) {
        None => None,
        Some(Ok(id)) => Some(id),
        Some(Err(e)) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let socket = match socketcan::CanSocket::open(&iface) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: cannot open {iface}: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    loop {
        let frame = match socket.read_frame() {
            Ok(f) => f,
            Err(e) => {
                eprintln!("can-echo: receive: {e}");
                continue;
            }
        };
        if frame.is_error_frame()
            || frame.is_extended()
            || only.is_some_and(|id| id != frame.raw_id())
        {
            continue;
        }
        let id = (frame.raw_id() + 0x300) & 0x7ff;
        let reply = StandardId::new(id as u16)
            .map(Id::from)
            .and_then(|id| socketcan::CanFrame::new(id, frame.data()));
        if let Some(reply) = reply
            && let Err(e) = socket.write_frame(&reply)
        {
            eprintln!("can-echo: send: {e}");
        }
    }
}
