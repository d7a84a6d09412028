"""The ``supple`` command run inside Python: ``python -m supple ...`` and the package's
``supple`` script take the same command lines as the Rust binary, with estimators written
in Python known as ``--estimator py:module:function``."""

import sys

from . import _supple


def main() -> None:
    """Runs the command line of this process and exits with its code."""
    sys.exit(_supple.main(["supple", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
