"""bench_color: the pieces that do not need a rendered sequence (the benchmark itself is a CLI run)."""

import argparse

from reebpose.bench_color import _flags
from reebpose.commands import add_params, params_from
from reebpose.config import SilhouetteParams


def test_flags_reproduce_the_silhouette_params():
    for params in (SilhouetteParams(), SilhouetteParams(chroma_threshold=0.2, close_radius=2, fill_holes=True)):
        parser = argparse.ArgumentParser()
        add_params(parser, SilhouetteParams)
        assert params_from(parser.parse_args(_flags(params)), SilhouetteParams) == params

