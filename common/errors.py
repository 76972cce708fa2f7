"""The project's exception hierarchy: every message names the bad value and what was expected."""


class TeleteachError(Exception):
    """Base of every error the project raises on purpose."""


class ConfigError(TeleteachError):
    """A configuration file or CLI override is invalid (names the file and the field)."""


class ScenarioError(ConfigError):
    """A scenario TOML file is invalid (names the file and the field)."""


class MessageError(TeleteachError):
    """A wire message failed validation. ``kind`` is the rejection counter it belongs to."""

    def __init__(self, kind: str, detail: str):
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


class TransportError(TeleteachError):
    """The transport could not be opened or used (bad endpoint, session failure)."""


class StationError(TeleteachError):
    """A station cannot start or run (e.g. the peer never appeared)."""
