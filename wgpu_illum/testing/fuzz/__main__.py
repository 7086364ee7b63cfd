"""``python -m wgpu_illum.testing.fuzz``: the fuzzer's command line (:mod:`wgpu_illum.testing.fuzz.cli`)."""

import sys

from wgpu_illum.testing.fuzz.cli import main

sys.exit(main())
