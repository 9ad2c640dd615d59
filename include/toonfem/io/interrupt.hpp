// SIGINT and SIGTERM as a request to stop, not a kill: the handler only records the signal (an
// async-signal-safe store), and the long loops — a run's steps and frames, the video writer, the
// wait for the gmsh child — poll interrupted() and unwind through their normal error path, so
// every temporary file is removed by the object that owns it and no output is claimed complete.
// This is the one piece of process-wide state in toonfem: a signal reaches a process, not an object.
#pragma once

#include "toonfem/math/result.hpp"

namespace toonfem::io {

/// Installs the handlers for SIGINT and SIGTERM (once per process). Each handler fires once: a
/// second Ctrl-C kills at once, for a user who does not want to wait for the cleanup.
void install_interrupt_handlers();
/// The signal received since the handlers were installed (SIGINT or SIGTERM), or 0.
int interrupted();
/// The error a loop returns when it stops for a signal: "interrupted by SIGINT".
Error interrupted_error();
/// The exit status of a run stopped by the signal: 128 + its number (130 SIGINT, 143 SIGTERM).
int interrupted_exit_code();

}  // namespace toonfem::io
