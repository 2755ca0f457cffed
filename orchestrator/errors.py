"""The engine's own exceptions, in a module that imports nothing of the engine, so
that any module may raise them without importing the module that catches them
(``archive`` and ``scenario`` both raise ScenarioError; the algorithms and the
Master both raise MasterError)."""


class ScenarioError(ValueError):
    """A scenario that cannot run, with the file and the key at fault."""


class MasterError(RuntimeError):
    """A run the master itself had to stop (not an FMU's failure)."""
