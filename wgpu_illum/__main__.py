import sys

from wgpu_illum.cli import main

sys.exit(main())
