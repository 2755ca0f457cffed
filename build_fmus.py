"""Build every FMU of the project into build/fmus/ (see ``python build_fmus.py -h``)."""

import sys

from fmus.build import main

if __name__ == "__main__":
    sys.exit(main())
