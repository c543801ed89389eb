"""``python -m dexmanip.cli``: the ``dexmanip`` command."""

from . import main

main()
