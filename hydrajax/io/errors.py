"""The error of a data file that cannot be used (a record, a bench export, an input
table). Configuration and model files raise :class:`hydrajax.io.schema.ConfigError`."""


class DataError(ValueError):
    """Unusable data; the message names the file, the line or column, the value found
    and what was expected."""
