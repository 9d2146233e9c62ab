"""Domain errors.  A user mistake is a ``UserError``: the CLI prints its one-line message and exits 2."""


class UserError(Exception):
    """A mistake in what the user asked for: the message names the file, key or variable."""

    exit_code = 2


class ScenarioError(UserError, ValueError):
    """A scenario file that is malformed or asks for something impossible."""


class MachineError(RuntimeError):
    """What a run needs that the machine lacks now (a full temporary folder, a process or file limit, a working
    folder deleted): not the user's mistake, nor the FMU's."""


class BuildError(RuntimeError):
    """An FMU that could not be built or does not validate."""


class FmuError(RuntimeError):
    """A failed FMI call: names the instance, the function, the simulation time and the FMU's log."""

    def __init__(self, instance, function, time, status, log_lines):
        self.instance = instance
        self.function = function
        self.time = time
        self.status = status
        self.log_lines = list(log_lines)
        tail = " | ".join(self.log_lines[-3:]) if self.log_lines else "(the FMU logged nothing)"
        super().__init__(f"{instance}: {function} failed with status {status} at t = {time:.6g} s: {tail}")
