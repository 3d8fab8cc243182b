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
