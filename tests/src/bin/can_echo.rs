//! `can-echo`: the baseline of the latency bench. Reads a frame and writes one back with the
//! identifier plus 0x300 and the same payload, nothing else: what any program on the bus pays
//! for the kernel's CAN stack and two system calls.
//!
//! `can-echo [IFACE]` (default `vcan0`); runs until killed.

use socketcan::{EmbeddedFrame as _, Frame as _, Id, Socket as _, StandardId};

fn main() -> std::process::ExitCode {
    let iface = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "vcan0".to_owned());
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
        if frame.is_error_frame() || frame.is_extended() {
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
