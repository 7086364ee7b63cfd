"""Test tooling: the fuzzer and its generators (imports hypothesis). Never imported by the runtime."""
