//! The processes' event loop: a WaitSet run until a signal, where the first wake-up that fails
//! stops the loop and hands its error back (a WaitSet callback can only say stop or continue).

use crate::Ipc;
use iceoryx2::prelude::CallbackProgression;
use iceoryx2::waitset::{WaitSet, WaitSetAttachmentId, WaitSetRunError, WaitSetRunResult};

/// Runs `waitset`, calling `step` on every wake-up: `Err` from `step` ends the loop and is
/// returned as the outer error; otherwise the WaitSet's own outcome is returned.
pub fn run_until_error<E>(
    waitset: &WaitSet<Ipc>,
    mut step: impl FnMut(WaitSetAttachmentId<Ipc>) -> Result<(), E>,
) -> Result<Result<WaitSetRunResult, WaitSetRunError>, E> {
    let mut failure = None;
    let result = waitset.wait_and_process(|id| match step(id) {
        Ok(()) => CallbackProgression::Continue,
        Err(e) => {
            failure = Some(e);
            CallbackProgression::Stop
        }
    });
    match failure {
        Some(e) => Err(e),
        None => Ok(result),
    }
}
