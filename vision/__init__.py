"""Pure image functions: camera model and calibration, lines, doorplates, OCR.

The camera model and calibration arrive with issue 4 of the tracker, perception with issue 5.
"""

__all__: list[str] = []
