"""Runs the examples of a documentation page and compares what they print with what the
page shows.

A page (``docs/**/*.md``, MyST Markdown) is run top to bottom in a fresh, empty folder:

- a ```` ```console ```` block holds commands (``$ ...``, continued with a trailing
  ``\\``), each followed by the output the page shows for it. ``rtplan`` commands run in
  this process (``rtplan.cli.main.main``, stdout and stderr captured, stderr after
  stdout); any other command runs in the shell. Its output must match the shown one
  line for line, trailing spaces aside, where ``...`` in a shown line stands for any text
  (doctest's ELLIPSIS), so that a path that depends on where rtplan is installed can be
  elided;
- a ```` ```pycon ```` block is a doctest, run with the page's earlier ``pycon`` blocks'
  names in scope (ELLIPSIS on);
- a ```` ```{code-block} LANG ```` block with ``:caption: FILE`` is written to ``FILE`` in
  the folder, as a reader would save it;
- a ```` ```sh ```` block after a line that says ``*Synopsis*`` lists commands that are
  parsed, not run: each ``rtplan`` line must be a command line ``rtplan`` accepts (the
  tutorials run them); other lines (``pip``, ``dask``) are shown;
- a ```` ```{figure} ../images/run/PAGE--DIR--FILE.png ```` shows a picture the page's own
  commands draw (``DIR/FILE.png`` in the folder, ``--`` for each ``/``): the run must draw
  it, and the page's copy must be the same size in pixels; recording copies it;
- a block of any other language is shown, not run: it must be a file's content shown
  without a caption (``toml``, ``json``, ``csv``, ``text``, ``ini``, ``dot``) or follow a
  line that says ``*Not run here*`` and why.

``python tests/docpages.py PAGE...`` records: it runs the page and writes the outputs it
got into the page's console and pycon blocks where they differ from the shown ones, for a
page whose examples changed on purpose; a test then holds the page to them.
"""

from __future__ import annotations

import contextlib
import doctest
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs"
SHOWN_ONLY = ("toml", "json", "csv", "text", "ini", "dot")
NOT_RUN = "*Not run here*"
SYNOPSIS = "*Synopsis*"
FENCE = re.compile(r"^```(\{[\w-]+\})?\s*([\w-]*)[^\n]*\n(.*?)^```\s*$", re.M | re.S)
RUN_IMAGES = DOCS / "images" / "run"
CAPTION = re.compile(r"\A:caption:\s*(\S+)\s*\n(?::[\w-]+:[^\n]*\n)*\n?", re.S)


@dataclass
class Block:
    kind: str              # "console", "pycon", "file", "figure" or "shown"
    start: int             # offsets of the block's body in the page text
    end: int
    body: str
    line: int              # the page line of the fence
    path: str = ""         # for "file"


@dataclass
class Outcome:
    block: Block
    got: str               # the body as the run would show it
    faults: list[str] = field(default_factory=list)


def blocks(text: str, page: str = "page") -> list[Block]:
    """The page's fenced blocks, classified; a block that is neither run nor allowed to be
    shown raises ValueError naming its line."""
    found = []
    for m in FENCE.finditer(text):
        directive, lang, body = m.group(1), m.group(2), m.group(3)
        line = text.count("\n", 0, m.start()) + 1
        start, end = m.start(3), m.end(3)
        before = text[max(0, m.start() - 400):m.start()]
        fence = m.group(0).split("\n", 1)[0]
        if directive == "{figure}" and "/images/run/" in fence:
            found.append(Block("figure", start, end, body, line, fence.split(None, 1)[1]))
            continue
        if directive and directive != "{code-block}":
            continue                     # another directive (argparse, figure): no example
        if directive:
            cap = CAPTION.match(body)
            if cap is None:
                if lang in SHOWN_ONLY:
                    found.append(Block("shown", start, end, body, line))
                    continue
                raise ValueError(f"{page}: line {line}: a code-block without :caption: FILE")
            found.append(Block("file", start + cap.end(), end, body[cap.end():], line,
                               cap.group(1)))
        elif lang in ("console", "pycon"):
            found.append(Block(lang, start, end, body, line))
        elif lang == "sh" and SYNOPSIS in before[-300:]:
            found.append(Block("synopsis", start, end, body, line))
        elif lang in SHOWN_ONLY or NOT_RUN in before.rsplit("\n\n", 2)[-1] \
                or NOT_RUN in before[-200:]:
            found.append(Block("shown", start, end, body, line))
        else:
            raise ValueError(f"{page}: line {line}: a ```{lang or '(no language)'} block is "
                             f"neither run (console, pycon, code-block with :caption:) nor "
                             f"marked {NOT_RUN!r}")
    return found


def _commands(body: str) -> list[tuple[str, str]]:
    """(command, shown output) pairs of a console block."""
    pairs: list[tuple[str, list[str]]] = []
    lines = body.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("$ "):
            cmd = line[2:]
            while cmd.endswith("\\") and i + 1 < len(lines):
                i += 1
                cmd = cmd[:-1] + " " + lines[i].strip()
            pairs.append((cmd, []))
        elif pairs:
            pairs[-1][1].append(line)
        else:
            raise ValueError(f"console output before any command: {line!r}")
        i += 1
    return [(cmd, "\n".join(out)) for cmd, out in pairs]


def _run_command(cmd: str) -> str:
    words = shlex.split(cmd)
    if words and words[0] == "rtplan" and not any(c in cmd for c in "|><&;"):
        from rtplan.cli.main import main
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main(words[1:])
            except SystemExit:          # --help, --version
                pass
        text = out.getvalue() + err.getvalue()
    else:
        done = subprocess.run(cmd, shell=True, capture_output=True, text=True)
        text = done.stdout + done.stderr
    return "\n".join(line.rstrip() for line in text.rstrip("\n").splitlines())


def _matches(want: str, got: str) -> bool:
    want = "\n".join(line.rstrip() for line in want.rstrip("\n").splitlines())
    return doctest.OutputChecker().check_output(want + "\n", got + "\n", doctest.ELLIPSIS)


def run_page(path: Path, folder: Path, copy_figures: bool = False) -> list[Outcome]:
    """Run the page's blocks in ``folder`` (its working folder for the run); each run
    block's outcome, with its faults (empty where the page shows what the run printed).
    ``copy_figures``: copy the pictures the run drew into the page's figures."""
    text = path.read_text()
    found = blocks(text, str(path))
    outcomes = []
    globs: dict = {"__name__": "__docs__"}
    here = os.getcwd()
    os.chdir(folder)
    try:
        for b in found:
            if b.kind == "file":
                Path(b.path).parent.mkdir(parents=True, exist_ok=True)
                Path(b.path).write_text(b.body)
            elif b.kind == "console":
                shown, faults = [], []
                for cmd, want in _commands(b.body):
                    got = _run_command(cmd)
                    ok = _matches(want, got)
                    kept = want.rstrip("\n") if ok else got      # a match keeps its ...
                    shown.append(f"$ {cmd}" + (f"\n{kept}" if kept else ""))
                    if not ok:
                        faults.append(f"{path.name}: line {b.line}: `{cmd}` printed:\n{got}\n"
                                      f"--- the page shows:\n{want}")
                outcomes.append(Outcome(b, "\n".join(shown) + "\n", faults))
            elif b.kind == "pycon":
                outcomes.append(_run_pycon(path, b, globs))
            elif b.kind == "synopsis":
                outcomes.append(Outcome(b, b.body, _parse_synopsis(path, b)))
            elif b.kind == "figure":
                outcomes.append(Outcome(b, b.body, _figure(path, b, copy_figures)))
    finally:
        os.chdir(here)
    return outcomes


def _figure(path: Path, b: Block, copy: bool) -> list[str]:
    """The faults of a figure the page's run draws (run in the folder, the current one)."""
    import shutil
    shown = (path.parent / b.path).resolve()
    prefix = path.stem + "--"
    if shown.parent != RUN_IMAGES or not shown.name.startswith(prefix):
        return [f"{path.name}: line {b.line}: a drawn figure is images/run/{prefix}DIR--FILE"]
    drawn = Path(shown.name[len(prefix):].replace("--", "/"))
    if not drawn.is_file():
        return [f"{path.name}: line {b.line}: the run drew no {drawn}"]
    if copy:
        shown.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(drawn, shown)
    if not shown.is_file():
        return [f"{path.name}: line {b.line}: {b.path} is missing (record the page)"]
    if _png_size(shown) != _png_size(drawn):
        return [f"{path.name}: line {b.line}: {b.path} is {_png_size(shown)} pixels, the "
                f"run drew {_png_size(drawn)} (record the page)"]
    return []


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _parse_synopsis(path: Path, b: Block) -> list[str]:
    from rtplan.cli.main import build_parser
    faults = []
    for offset, line in enumerate(b.body.splitlines()):
        for part in line.split(";"):
            words = shlex.split(part, comments=True)
            if not words or words[0] != "rtplan" or "--help" in words or "--version" in words:
                continue
            err = io.StringIO()
            try:
                with contextlib.redirect_stderr(err):
                    build_parser(words[1:]).parse_args(words[1:])
            except SystemExit:
                faults.append(f"{path.name}: line {b.line + offset + 1}: `{part.strip()}` "
                              f"does not parse: {err.getvalue().strip()}")
    return faults


def _run_pycon(path: Path, b: Block, globs: dict) -> Outcome:
    parser = doctest.DocTestParser()
    test = parser.get_doctest(b.body, globs, path.name, str(path), b.line)
    got_parts: list[str] = []
    faults: list[str] = []

    class Recorder(doctest.DocTestRunner):
        def report_success(self, out, test, example, got):
            got_parts.append(_echo(example, example.want))         # keeps its ...

        def report_failure(self, out, test, example, got):
            got_parts.append(_echo(example, got))
            faults.append(f"{path.name}: line {b.line + example.lineno + 1}: "
                          f"{example.source.strip()!r} printed:\n{got}--- the page shows:\n"
                          f"{example.want}")

        def report_unexpected_exception(self, out, test, example, exc_info):
            import traceback
            got = "".join(traceback.format_exception_only(*exc_info[:2]))
            got_parts.append(_echo(example, "Traceback (most recent call last):\n  ...\n"
                                   + got))
            faults.append(f"{path.name}: line {b.line + example.lineno + 1}: "
                          f"{example.source.strip()!r} raised {got}")

    runner = Recorder(optionflags=doctest.ELLIPSIS, verbose=False)
    runner.run(test, out=lambda s: None, clear_globs=False)
    globs.update(test.globs)
    return Outcome(b, "".join(got_parts), faults)


def _echo(example: doctest.Example, got: str) -> str:
    lines = example.source.rstrip("\n").splitlines()
    src = ">>> " + lines[0] + "".join("\n... " + line for line in lines[1:])
    return src + "\n" + got


def pages() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


def record(path: Path) -> None:
    """Write what the page's examples print now into the page (see the module's doc)."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        outcomes = run_page(path, Path(tmp), copy_figures=True)
    text = path.read_text()
    for o in sorted(outcomes, key=lambda o: -o.block.start):
        text = text[:o.block.start] + o.got + text[o.block.end:]
    path.write_text(text)
    print(f"{path}: {len(outcomes)} blocks recorded", file=sys.stderr)


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        record(Path(arg).resolve())
