"""Stand-ins shared by the tests of maps: the study of a plane
(A2x in [5, 8] along t, A3y in [4, 6] along u, the rest fixed), its unit coordinates, and an
analysis whose count is a function of the point (no msolve)."""
from fractions import Fraction


def map_study(name: str, finest: int, resolution: int = 4, *, decimals: int = 4,
              batch_size: int = 8, extra: str = "") -> str:
    """The TOML of the plane's map (``extra``: more lines of its [map] table)."""
    return f"""
name = "{name}"
decimals = {decimals}
sigma = 1
timeout = 60
workers = 1
batch_size = {batch_size}
[params]
A2x = {{ range = [5, 8] }}
A3x = 1
A3y = {{ range = [4, 6] }}
d1 = 3.7
d2 = 3.3
d3 = 3.8
[map]
x = "A2x"
y = "A3y"
resolution = {resolution}
finest = {finest}
{extra}"""


def unit(values) -> tuple[float, float]:
    """The plane's (t, u) of a design's values."""
    return (float(Fraction(values["A2x"]) - 5) / 3, float(Fraction(values["A3y"]) - 4) / 2)


def analysis(count):
    """The engine's work for designs whose max_cusps is ``count(t, u)``: one ok row per
    sigma, with a one-boundary ladder."""
    def work(values, sigmas, timeout):
        c = count(*unit(values))
        for _ in sigmas:
            yield {"status": "ok", "error": None, "max_cusps": c, "n_boundaries": 1,
                   "boundaries": [1.0], "boundaries_exact": [{"lo": "1", "hi": "1"}],
                   "intervals": [{"lo": 0.0, "hi": 1.0, "cusps": 0},
                                 {"lo": 1.0, "hi": None, "cusps": c}]}
    return work
