"""The rows of a study folder's store that a rerun must reproduce (shared by the store's
fault tests and the study tests)."""

import sqlite3

# Everything of a trial row that does not depend on the machine (no times, no worker ids).
DETERMINISTIC = "study, key, scene_seed, repeat, spec, success, failure_reason, scores, result"


def rows_of(folder):
    """The deterministic columns of every trial in ``folder/trials.db``, sorted."""
    conn = sqlite3.connect(folder / "trials.db")
    try:
        return sorted(conn.execute(f"SELECT {DETERMINISTIC} FROM trials").fetchall())
    finally:
        conn.close()
