import sys

from hybrid_collision.cli import main

sys.exit(main())
