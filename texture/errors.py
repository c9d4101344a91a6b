"""Errors raised by the texture package.

The tree::

    TextureError
     ├── ImageInputError(TextureError, ValueError)   an image of the wrong dtype, shape or size
     ├── DatasetError(TextureError, ValueError)      folders, files and classes of a data set
     │    └── ImageFileError(DatasetError)           an image file that cannot be read: missing,
     │                                               of another format, truncated or damaged,
     │                                               not 8-bit, or above the pixel limit
     ├── FeatureNameError(TextureError, ValueError)  an unknown feature name
     ├── ModelError(TextureError, ValueError)        a model file that cannot be used
     ├── ParameterError(TextureError, ValueError)    an argument the data cannot support (k, folds)
     └── OutputError(TextureError, OSError)          a report file or figure that cannot be written

Every message names the offending value and says what to do about it.
"""


class TextureError(Exception):
    """Base of every error raised by :mod:`texture`."""


class ImageInputError(TextureError, ValueError):
    """An image array has the wrong dtype, number of channels or size."""


class DatasetError(TextureError, ValueError):
    """A data set cannot be built: missing, empty or unreadable inputs, or too few classes."""


class ImageFileError(DatasetError):
    """An image file that :func:`texture.imagefile.read_image_file` will not decode: missing,
    not a file of a supported format, truncated or damaged, not 8-bit, or larger than the
    pixel limit. The message names the file (printable whatever its name's bytes)."""


class FeatureNameError(TextureError, ValueError):
    """A feature name is not one of the known feature names."""


class ModelError(TextureError, ValueError):
    """A saved texture model is unreadable, of another version, or does not fit the input."""


class ParameterError(TextureError, ValueError):
    """An argument out of range or one the data cannot support: k, folds, shapes, levels."""


class OutputError(TextureError, OSError):
    """A report file or a figure cannot be written (a missing or read-only folder, a full disk)."""
