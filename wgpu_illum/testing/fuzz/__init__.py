"""Fuzzing: hostile scene files and mesh files through the same path as the command line.

Every case is a folder holding a scene file (TOML or JSON) and, when the scene refers to them, mesh
files, links, a FIFO or a folder.  The case is run in-process exactly as the command line runs it::

    wgpu_illum.cli.main(["render", SCENE, "-o", OUT.png, "--size", "16x12", "--quiet"])

with stdout and stderr captured, and it passes when the outcome is one of the two documented ones:

* **rendered**: exit status 0, the PNG exists with the requested size, nothing on stderr but one-line
  ``wgpu-illum: ...`` notes (a warning for a scene with no objects, progress of a long light-map unwrap), the path
  (and only it) on stdout, no temporary file left beside it;
* **rejected**: exit status 2 and exactly one stderr line ``wgpu-illum: error: ...`` (printable,
  naming the scene file), nothing on stdout, no output file.

Anything else is a **crash**: an exception escaping ``main`` (a traceback), another exit status
(4 would be a GPU error, 5 an I/O error), an error logged by wgpu (a GPU fault), a malformed error
line, a render of a case that must be refused (a glTF buffer outside the folder under
``--restrict-paths``), or a case that runs longer than the per-case limit (``SIGALRM``, also when
the code under test swallows its exception).  An error about the output path names the output
instead of the scene.

Isolation (``isolate.py``, the default of the command line): the cases run in a worker process
that reports each case as JSON lines before and after it; a worker that dies of a signal
(``SIGSEGV``), goes silent past the limit + 5 s (a native hang: "hang over 30 s") or whose
resident set passes 4 GiB is killed, its case recorded as a crash, and a new worker goes on from
the next case of the same seeded stream.  Each case's peak RSS (VmHWM, reset before the case) is
reported; the summary lists the slowest ten and the largest ten.

The cases come from hypothesis strategies (:func:`cases`):

* ``valid``: a well-formed scene (camera, 0-3 lights of each kind, materials, 0-3 objects from
  cheap primitives or small generated mesh files) - most of them render;
* ``mutated``: a valid scene with 1-4 edits: a value of the wrong type, a field deleted, an unknown
  field (near-misses such as ``atenuation`` or ``fov`` get a "did you mean"), NaN, +-Inf, negative,
  zero, tiny and huge numbers (1e308, 10**9, 2**64, 10**400), enormous sizes (width 10**9,
  segments 10**7, divisions [10**7, 1]), long strings, many copies of a light or an object, deep
  nesting (10..10**5 levels of arrays or tables), hostile mesh paths (``..``, absolute, ``~user``,
  NUL, lone surrogates, 5000 characters, a folder, a FIFO, a link to ``/dev/zero``, a link loop);
* ``bytes``: a valid file edited at the byte level: truncated, bytes inserted or replaced (invalid
  UTF-8, NUL, brackets, quotes, digits), a chunk duplicated, a UTF-8 BOM, UTF-16;
* ``mesh``: a valid scene whose object is a malformed mesh file (OBJ, OFF, PLY, STL): NaN/Inf and
  beyond-float32 vertices, indices out of range or negative, zero-area, duplicate and non-manifold
  faces, zero or NaN normals, lying header counts (10**9 vertices), truncation, no faces;
* ``junk``: no scene at all: random bytes, random text, empty, whitespace, a top-level array;
* the hostile-file families of ``families.py`` (``sidefile``: glTF URIs and OBJ mtllib / map_Kd;
  ``image``: decompression bombs, lying headers, truncated files, FIFOs and folders as maps;
  ``texels``: extreme EXR values in every map kind; ``unwrap``: light maps on meshes that stress
  the unwrapper; ``output``: long and odd output names).

Shares (``shares.SHARES``, exact: each family is a block of cases of its own): the classic
flavours above 70 % (seed 1, 1000 cases: valid 11 %, mutated 34 %, bytes 15 %, mesh 4 %, junk 6 %),
sidefile 8 %, image 6 %, texels 6 %, unwrap 4 %, output 6 %.

Output size.  Most cases run with ``--size 16x12`` (the scene's own size is then overridden, so
width 10**9 in the file is still rejected, but a valid 16384 x 16384 is not rendered).  About one
in five runs *without* ``--size`` to exercise the scene's own output settings; those cases are
kept cheap: a case runs without ``--size`` only when its file was not edited at the byte level and
the output size it asks for is at most 64 x 64 (or is not a valid size at all, and so is
rejected); any other case is run with ``--size`` (the validator allows up to 16384 x 16384, which
is valid input but far too slow to render per fuzz case on a CPU: 8192 x 8192 takes ~30 s and
9 GB here, and 16384 x 16384 currently fails outright - its 4 GiB colour target exceeds lavapipe's
2 GiB limit, see tests/testing/test_fuzz.py::test_largest_valid_output_size_fails_cleanly).

The package: ``files`` (a case and the writers of its files), ``strategies``, ``mutations`` and
``families`` (the hypothesis strategies; hypothesis is a test dependency, imported only by these
three, by ``campaign.run`` and by the worker), ``bombs`` (hostile image bytes), ``named`` (the named
bad inputs), ``runner`` (one case run and judged), ``campaign`` (many cases and their counts),
``isolate`` (worker processes), ``longrun`` (one Renderer over many frames), ``cli``.

``python -m wgpu_illum.testing.fuzz --cases N [--seed S] [--families a,b] [--no-isolate]`` runs N
cases with a progress line and prints the counts (``make fuzz`` runs 10**4).  ``python -m wgpu_illum.testing.fuzz --longrun 1000`` draws 1000 frames
with one Renderer while the lights and the camera move, printing process memory and GPU object
counts every 100 frames.
"""
