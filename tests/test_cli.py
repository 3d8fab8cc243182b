from reebpose import cli


def test_every_subcommand_has_help(capsys):
    parser = cli.build_parser()
    for name in cli.command_modules():
        try:
            parser.parse_args([name, "--help"])
        except SystemExit as exc:
            assert exc.code == 0
        out = capsys.readouterr().out
        assert "usage: reebpose" in out and len(out) > 200


def test_tuple_params_take_comma_separated_numbers():
    import argparse

    import pytest

    from reebpose.commands import add_params, params_from
    from reebpose.config import FitParams

    parser = argparse.ArgumentParser()
    add_params(parser, FitParams)
    got = params_from(parser.parse_args(["--head-cue-growth", "2.5,5"]), FitParams)
    assert got.head_cue_growth == (2.5, 5.0) and params_from(parser.parse_args([]), FitParams) == FitParams()
    for bad in ("3", "3,x", "1,2,3"):
        with pytest.raises(SystemExit):
            parser.parse_args(["--head-cue-growth", bad])
