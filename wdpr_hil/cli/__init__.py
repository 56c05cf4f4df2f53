"""The ``wdpr-hil`` command: one module per command; all argparse code of the harness
lives here.  :func:`main` is the entry point (:mod:`wdpr_hil.cli.app`)."""


def main(argv=None):
    """Run ``wdpr-hil`` (see :func:`wdpr_hil.cli.app.main`)."""
    from wdpr_hil.cli.app import main as app_main
    return app_main(argv)
