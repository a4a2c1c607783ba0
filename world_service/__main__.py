import sys

from ._service import main

sys.exit(main())
