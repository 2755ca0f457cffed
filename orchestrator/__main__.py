from .cli import main
from .slave import exit_without_teardown

exit_without_teardown(main())
