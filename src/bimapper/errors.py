"""Error types shared by the package.

Every error names the file, key or value that is wrong and what was expected, so a user can fix
the input without reading a stack trace.
"""


class BimapperError(Exception):
    """Base class of the package's user-facing errors."""


class ConfigError(BimapperError, ValueError):
    """A configuration value, key or file is invalid (the message names the dotted key)."""


class RigError(BimapperError, ValueError):
    """A camera-rig file is invalid (the message names the file, camera and field)."""


class BatchError(BimapperError, ValueError):
    """A batch or sample does not follow the batch schema (the message names the key)."""


class MapSourceError(BimapperError, ValueError):
    """A map source was built or queried with invalid input (the message names the layer)."""


class DatasetError(BimapperError, ValueError):
    """A dataset on disk is missing, incomplete or malformed (the message names the path and the fix)."""
