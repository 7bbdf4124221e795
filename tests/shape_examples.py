"""One instance of every registered shape, the file outlines from ``examples/shapes/``."""
from pathlib import Path

from flow.shapes import SHAPES, GeoFile, PolylineFile

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "shapes"


def example_shape(kind: str):
    """The default instance of ``kind``; the shipped example outlines for the file kinds."""
    if kind == "polyline":
        return PolylineFile(str(EXAMPLES / "teardrop.txt"), scale=0.05)
    if kind == "geo":
        return GeoFile(str(EXAMPLES / "dshape.geo"))
    return SHAPES[kind]()
