"""reproduce: what `nullspace reproduce NAME --json` writes."""

import json

import nullspace as ns


def without_times(r):
    # the stage times vary; the CLI's files also record their command line
    return {k: v for k, v in r.items() if k not in ("seconds", "stages", "command")}


def test_reproduce_equals_the_cli_json(cli, tmp_path):
    r = ns.reproduce("table-3.2", trials=2, seed=3)
    cli("reproduce", "table-3.2", "--trials", 2, "--seed", 3, "--json", tmp_path / "r.json")
    assert without_times(r) == without_times(json.loads((tmp_path / "r.json").read_text()))
    # The thesis' local linear rows, then the model chosen by --model auto under each objective.
    assert [row["method"] for row in r["rows"]] == ["lwcc", "lwcp", "auto-lwcc", "auto-lwcp"]
    assert r["trials"] == 2
