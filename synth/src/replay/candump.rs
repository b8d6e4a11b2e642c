//! Reading a candump log (`candump -L`, `synth generate --candump`) for replay: the lines are
//! read by `fdid_can::candump` (format and line errors there), and only classic CAN data
//! frames are replayed: CAN FD frames (`ID##…`), remote frames (`ID#R`) and error frames are
//! errors naming their line, like a line that cannot be read. The frames are replayed raw, as
//! logged.

use fdid_can::candump::{self, Problem};

use super::{ReplayError, ReplayFrame};

/// What is wrong with a candump line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CandumpProblem {
    /// The line cannot be read.
    #[error(transparent)]
    Line(#[from] Problem),
    /// A CAN FD frame.
    #[error("a CAN FD frame (`ID##…`): only classic CAN data frames `ID#HEX` are replayed")]
    FdFrame,
    /// A remote (RTR) frame.
    #[error("a remote frame (`ID#R`): only classic CAN data frames `ID#HEX` are replayed")]
    RemoteFrame,
    /// An error frame.
    #[error("an error frame (`2xxxxxxx#…`): only classic CAN data frames `ID#HEX` are replayed")]
    ErrorFrame,
}

/// The frames of a candump log and the interface names it logs (a frame's `interface` is an
/// index into them, in order of first appearance). Frames are sorted by time (stable, so
/// frames of one timestamp keep their order).
///
/// # Errors
/// [`ReplayError::Candump`] naming `path`, the line (from 1) and what was expected.
pub fn parse(text: &[u8], path: &str) -> Result<(Vec<ReplayFrame>, Vec<String>), ReplayError> {
    let mut frames = Vec::with_capacity(text.len() / 32 + 1);
    let mut interfaces: Vec<String> = Vec::new();
    for record in candump::records(text) {
        let error = |line, problem, text| ReplayError::Candump {
            path: path.to_owned(),
            line,
            problem,
            text,
        };
        let line = record.map_err(|e| error(e.line, e.problem.into(), e.text))?;
        let (record, f) = (line.record, &line.record.frame);
        let unreplayable = [
            (f.fd, CandumpProblem::FdFrame),
            (f.rtr, CandumpProblem::RemoteFrame),
            (f.error, CandumpProblem::ErrorFrame),
        ];
        if let Some(&(_, problem)) = unreplayable.iter().find(|(set, _)| *set) {
            return Err(error(line.number, problem, candump::excerpt(line.text)));
        }
        let index = match interfaces.iter().position(|i| i == record.interface) {
            Some(i) => i,
            None => {
                interfaces.push(record.interface.to_owned());
                interfaces.len() - 1
            }
        };
        frames.push(ReplayFrame {
            time_ns: record.time_ns,
            interface: u16::try_from(index).unwrap_or(u16::MAX),
            frame: record.frame,
        });
    }
    frames.sort_by_key(|f| f.time_ns);
    Ok((frames, interfaces))
}
