"""``r2rdreamer demo --out DIR`` replaces only a folder an earlier demo made."""

from r2rdreamer.cli import main
from r2rdreamer.commands.demo import MARKER, prepare_out


def test_demo_refuses_a_folder_it_did_not_make_and_leaves_it(tmp_path, capfd):
    mine = tmp_path / "results"
    mine.mkdir()
    (mine / "thesis.tex").write_text("months of work")
    assert main(["demo", "--out", str(mine)]) == 2
    err = capfd.readouterr().err.strip()
    assert err.count("\n") == 0 and "did not make" in err and str(mine) in err
    assert (mine / "thesis.tex").read_text() == "months of work"
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["demo", "--out", str(afile)]) == 2
    assert afile.read_text() == "x"


def test_demo_replaces_its_own_output_and_accepts_an_empty_folder(tmp_path):
    out = tmp_path / "demo_output"
    prepare_out(out)  # new
    assert (out / MARKER).is_file()
    (out / "old_run.json").write_text("{}")
    prepare_out(out)  # its own: replaced
    assert sorted(p.name for p in out.iterdir()) == [MARKER]
    empty = tmp_path / "empty"
    empty.mkdir()
    prepare_out(empty)
    assert (empty / MARKER).is_file()
