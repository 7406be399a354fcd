"""Writing outputs: every target checked before any work, nothing clobbered, nothing half-written,
modes kept; and which model a --model value names."""

import os
import stat
import time

import pytest
from helpers import BUNDLED

from rtplan import ModelError, load_model
from rtplan.cli.main import main
from rtplan.output.files import OutputFile, OutputFolder


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(capsys, *argv, needle=""):
    code, _, err = run(capsys, *argv)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("rtplan: error: ") and needle in err, err
    return err


def leftovers(folder):
    """Temporary or staging files rtplan may have left."""
    return sorted(p.name for p in folder.rglob("*") if p.name.startswith("."))


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield
    os.umask(old)


# -- single files ------------------------------------------------------------------------------

def test_a_device_is_refused_and_left_alone(capsys):
    one_line_error(capsys, "model", "explicit", "-o", "/dev/full", needle="is a device")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_a_fifo_is_refused_and_left_alone(tmp_path, capsys):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    one_line_error(capsys, "model", "explicit", "-o", str(fifo), needle="is a FIFO")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_folder_is_refused(tmp_path, capsys):
    one_line_error(capsys, "model", "explicit", "-o", str(tmp_path), needle="is a folder")


def test_a_symlink_is_written_through(tmp_path, capsys):
    real = tmp_path / "real.toml"
    real.write_text("old")
    link = tmp_path / "link.toml"
    link.symlink_to(real)
    code, out, _ = run(capsys, "model", "explicit", "-o", str(link))
    assert code == 0 and f"wrote {link}" in out
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert load_model(real).transitions.tolist() == load_model(BUNDLED).transitions.tolist()
    assert leftovers(tmp_path) == []


def test_new_files_follow_the_umask_and_old_ones_keep_their_mode(tmp_path, capsys, umask_027):
    new = tmp_path / "new.toml"
    assert run(capsys, "model", "explicit", "-o", str(new))[0] == 0
    assert stat.S_IMODE(new.stat().st_mode) == 0o640
    old = tmp_path / "old.toml"
    old.write_text("x")
    old.chmod(0o604)
    assert run(capsys, "model", "explicit", "-o", str(old))[0] == 0
    assert stat.S_IMODE(old.stat().st_mode) == 0o604 and old.read_text().startswith("#")


def test_a_missing_or_unwritable_folder_is_refused_before_the_model_is_read(tmp_path, capsys):
    one_line_error(capsys, "model", "explicit", "--model", str(tmp_path / "absent.toml"),
                   "-o", str(tmp_path / "no" / "x.toml"), needle="--output")
    one_line_error(capsys, "model", "explicit", "-o", "/proc/x.toml", needle="cannot write")
    one_line_error(capsys, "model", "explicit", "-o", "", needle="is empty")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "keep.txt"
    target.write_text("previous")
    out = OutputFile(target)

    def no_rename(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", no_rename)     # the last step of the write fails
    with pytest.raises(ModelError, match="cannot be written .No space left on device."):
        out.write("new")
    assert target.read_text() == "previous" and leftovers(tmp_path) == []


# -- sets of files -----------------------------------------------------------------------------

def test_an_output_set_is_all_or_nothing(tmp_path):
    folder = tmp_path / "out"
    first = OutputFolder(folder, ["a.txt", "b.txt", "c.txt"])
    with first:
        first.add("a.txt", "1")
        first.add("c.txt", "1")
        written = first.commit()
    assert written == [folder / "a.txt", folder / "c.txt"]
    assert sorted(p.name for p in folder.iterdir()) == ["a.txt", "c.txt"]
    (folder / "mine.txt").write_text("the user's")
    # a second run that fails after staging leaves the first set as it was
    with pytest.raises(RuntimeError), OutputFolder(folder, ["a.txt", "b.txt", "c.txt"]) as second:
        second.add("a.txt", "2")
        raise RuntimeError("a fault mid-run")
    assert (folder / "a.txt").read_text() == "1" and leftovers(tmp_path) == []
    # a complete second run replaces the set: a file it no longer writes goes, others stay
    third = OutputFolder(folder, ["a.txt", "b.txt", "c.txt"])
    with third:
        third.add("a.txt", "3")
        third.add("b.txt", "3")
        third.commit()
    assert sorted(p.name for p in folder.iterdir()) == ["a.txt", "b.txt", "mine.txt"]
    assert (folder / "a.txt").read_text() == "3" and leftovers(tmp_path) == []


def test_a_failed_first_run_leaves_no_folder(tmp_path):
    folder = tmp_path / "fresh"
    with pytest.raises(RuntimeError), OutputFolder(folder, ["a.txt"]) as out:
        out.add("a.txt", "1")
        raise RuntimeError("fault")
    assert not folder.exists() and leftovers(tmp_path) == []


def test_out_faults_are_found_before_any_work(tmp_path, capsys):
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").mkdir()                     # a folder where a file must go
    start = time.monotonic()
    one_line_error(capsys, "sensitivity", "--out", str(out), "--samples", "2000",
                   needle="report.md: is a folder")
    assert time.monotonic() - start < 5             # the analysis alone takes longer
    assert sorted(p.name for p in out.iterdir()) == ["report.md"]
    one_line_error(capsys, "sensitivity", "--out", "/proc/x", needle="cannot write")
    one_line_error(capsys, "compare-ql", "--out", str(tmp_path / "a" / "b"),
                   needle="does not exist")
    (tmp_path / "file").write_text("x")
    one_line_error(capsys, "compare-ql", "--out", str(tmp_path / "file"), needle="is a file")


def test_a_run_writes_its_whole_set(tmp_path, capsys):
    out = tmp_path / "sens"
    code, _, _ = run(capsys, "sensitivity", "--samples", "20", "--no-switching", "--out",
                     str(out), "--quiet")
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.json", "report.md",
                                                     "samples.png", "tornado.png"]
    # again without samples: the old samples.png is not left to mix with the new report
    assert run(capsys, "sensitivity", "--samples", "0", "--no-switching", "--out", str(out),
               "--quiet")[0] == 0
    assert "samples.png" not in {p.name for p in out.iterdir()}
    assert leftovers(tmp_path) == []


# -- which model --------------------------------------------------------------------------------

def test_a_bare_name_is_the_bundled_model_unless_a_model_file_has_it(tmp_path, capsys,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "yuan2021").mkdir()                  # a folder does not hide the bundled model
    from rtplan.model import bundled_models
    code, out, _ = run(capsys, "solve", "--exact")
    assert code == 0 and f"read {bundled_models()['yuan2021']} (model yuan2021)" in out
    one_line_error(capsys, "solve", "--exact", "--model", "", needle="--model: is empty")
    one_line_error(capsys, "solve", "--exact", "--model", "./yuan2021", needle="is a folder")
    (tmp_path / "yuan2021").rmdir()
    (tmp_path / "yuan2021").write_text(BUNDLED.read_text().replace('name = "yuan2021"',
                                                                   'name = "local"'))
    code, out, _ = run(capsys, "solve", "--exact", "--model", "yuan2021")
    assert code == 0 and "read yuan2021 (model local)" in out


def test_model_files_that_are_not_regular_files(tmp_path, capsys):
    fifo = tmp_path / "m.toml"
    os.mkfifo(fifo)
    one_line_error(capsys, "solve", "--exact", "--model", str(fifo), needle="not a regular file")
    one_line_error(capsys, "solve", "--exact", "--model", "/dev/zero", needle="not a regular")


def test_a_utf8_bom_and_the_index_form_of_the_initial_state_are_accepted(tmp_path):
    text = BUNDLED.read_text().replace('initial = "NR-Neu-No"', "initial = [0, 0, 0]")
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    model = load_model(path)
    assert model.states[model.initial].name == "NR-Neu-No"


def test_messages_show_plain_numbers(tmp_path):
    text = BUNDLED.read_text().replace("stop = 0.3", "stop = -0.1").replace(
        "continue = 0.4", "continue = 0.8")
    path = tmp_path / "neg.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        load_model(path)
    assert "probability -0.1 is negative" in str(info.value)
    assert "np." not in str(info.value)


def test_the_stationary_lp_prints_its_table(capsys):
    code, out, _ = run(capsys, "solve", "--exact", "--form", "stationary", "--method", "lp")
    assert code == 0
    head = out.splitlines()[1]
    assert head.startswith("method lp, gamma 0.95, precision 1e-09") and "converged yes" in head
    assert "every round: the stationary form" in out


# -- limits checked up front -------------------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["compare-ql", "--seed", "-1"], "--seed: -1: must be at least 0"),
    (["compare-ql", "--epochs", "99999999"], "--epochs: 99999999: must be at most"),
    (["compare-ql", "--episodes", "100000", "--epochs", "5000"], "training sessions"),
    (["sensitivity", "--seed", "-1"], "--seed: -1"),
    (["sensitivity", "--concentration", "inf"], "--concentration: inf: must be a finite"),
    (["sensitivity", "--concentration", "1e-300", "--samples", "5", "--no-switching"],
     "--concentration: 1e-300: is too small"),
    (["sensitivity", "--samples", "1000000000000"], "--samples"),
    (["sensitivity", "--radius", "2.5"], "--radius: 2.5: must be at most 2"),
    (["solve", "--exact", "--form", "stationary", "--method", "value-iteration", "--precision",
      "inf"], "--precision: inf: must be a finite number"),
])
def test_options_out_of_their_domain(tmp_path, capsys, argv, needle):
    if argv[0] == "sensitivity":
        argv = [*argv, "--out", str(tmp_path / "out")]
    start = time.monotonic()
    one_line_error(capsys, *argv, needle=needle)
    assert time.monotonic() - start < 10          # refused before the work, not after
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("edit, entry", [("max_rounds = 50", "max_rounds = 1000000000"),
                                         ("max_triggers = 15", "max_triggers = 100000000")])
def test_a_model_too_large_for_memory_is_refused_with_the_estimate(tmp_path, capsys, edit,
                                                                   entry):
    path = tmp_path / "big.toml"
    path.write_text(BUNDLED.read_text().replace(edit, entry))
    err = one_line_error(capsys, "solve", "--exact", "--model", str(path),
                         needle="GiB of memory")
    assert f"episode.{entry.split()[0]}" in err
