"""One instance of every registered shape, the file outlines from ``studies/shapes/``."""
from pathlib import Path

from flow.shapes import SHAPES, GeoFile, PolylineFile

EXAMPLES = Path(__file__).resolve().parents[1] / "studies" / "shapes"


def example_shape(kind: str):
    """The default instance of ``kind``; the shipped outlines (studies/shapes) for the file kinds."""
    if kind == "polyline":
        return PolylineFile(str(EXAMPLES / "teardrop.txt"), scale=0.05)
    if kind == "geo":
        return GeoFile(str(EXAMPLES / "dshape.geo"))
    return SHAPES[kind]()
