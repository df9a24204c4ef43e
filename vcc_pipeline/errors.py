"""Typed errors. Library code raises these; only the CLI turns them into exit codes."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


class VccError(Exception):
    """Base class of every error the pipeline raises on purpose."""


class InputError(VccError):
    """Invalid input: a pipeline, a scene or a plugin choice (CLI exit status 2)."""


class ConfigError(InputError):
    """A pipeline file (or an override) is invalid.

    The message names the file, the key path, the bad value and the allowed values.
    """

    def __init__(
        self,
        message: str,
        *,
        file: Path | str | None = None,
        key: str | None = None,
        value: object = None,
        allowed: Iterable[str] | str | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.key = key
        self.value = value
        self.allowed = allowed
        parts = []
        if file is not None:
            parts.append(str(file))
        if key is not None:
            parts.append(f"{key} = {_show(value)}" if value is not None else key)
        where = ": ".join(parts)
        text = f"{where}: {message}" if where else message
        if allowed is not None:
            listed = allowed if isinstance(allowed, str) else ", ".join(allowed)
            text += f" (allowed: {listed})"
        super().__init__(text)

    def with_file(self, file: Path | str) -> ConfigError:
        """The same error naming ``file``, for a caller that knows which file the key came
        from (a backend validating its options does not); unchanged if it names one."""
        if self.file is not None:
            return self
        named = ConfigError(self.message, file=file, key=self.key, value=self.value, allowed=self.allowed)
        named.__cause__ = self.__cause__
        return named


class SceneError(InputError):
    """A scene file is missing, malformed or inconsistent."""


class PluginError(InputError):
    """A plugin is missing, broken, duplicated or incompatible with the pipeline."""


class StageError(VccError):
    """A stage failed during a run (CLI exit status 1)."""

    def __init__(self, stage: str, backend: str, message: str) -> None:
        self.stage = stage
        self.backend = backend
        super().__init__(f"stage {stage} (backend {backend!r}): {message}")


def _show(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    return str(value)
