"""mypy over the [tool.mypy] files of pyproject.toml (src/manyquad and kernels/), through mypy's API.

kernels/ installs as manyquad.kernels (pyproject's package-dir), which mypy cannot see through the editable
install's import hook, so its files are checked under that name (and the overrides for manyquad.kernels.* apply).
Run by `make typecheck`; extra arguments go to mypy.
"""

import sys

from mypy import build
from mypy.errors import CompileError
from mypy.main import process_options
from mypy.modulefinder import BuildSource

sources, options = process_options(sys.argv[1:])
for i, s in enumerate(sources):
    if s.module == "kernels" or s.module.startswith("kernels."):
        sources[i] = BuildSource(s.path, "manyquad." + s.module, s.text)
try:
    messages = build.build(sources, options).errors
except CompileError as e:
    messages = e.messages
print(*messages, sep="\n")
errors = sum(": error:" in m for m in messages)
files = len({m.split(":", 1)[0] for m in messages if ": error:" in m})
print(
    f"Found {errors} errors in {files} files" if errors else "Success: no issues found",
    f"(checked {len(sources)} source files)",
)
sys.exit(1 if errors else 0)
