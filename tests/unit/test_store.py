"""cvpst.store.plan_reuse: the one rule by which compare and sweep reuse saved records."""
from cvpst.store import plan_reuse


def test_each_kind_of_saved_record_is_reused_redone_or_named_stale():
    saved = {
        "absent": None,
        "same": {"success": True, "x": 1, "settings": {"a": 2}},
        "same_failed": {"success": False, "x": 1, "settings": {"a": 2}},
        "other_failed": {"success": False, "x": 2, "settings": {"a": 2}},
        "other": {"success": True, "x": 2, "settings": {"a": 2}},
        "other_too": {"success": True, "x": 3, "settings": {"a": 1}},
    }
    wanted = {"x": 1, "settings": {"a": 2}}
    for retry in (False, True):
        todo, redo, stale = plan_reuse(list(saved), saved.get, lambda t: wanted, lambda t, s: ["x", "settings"],
                                       retry, lambda t: f"records/{t}")
        expected = ["absent", "other_failed"] if not retry else ["absent", "same_failed", "other_failed"]
        assert sorted(todo) == sorted(expected)
        assert sorted(redo) == sorted(t for t in expected if t != "absent")
        assert stale == ["records/other: x: saved 2, asked 1",
                         "records/other_too: x: saved 3, asked 1; settings.a: saved 1, asked 2"]
