"""The real Jenkins sessions of DANDI 000070, downloaded with the ``dandi`` client."""

from __future__ import annotations

from pathlib import Path

from jenkins_env.errors import DataError

DANDISET = "000070"
JENKINS_SESSIONS = ("20090912", "20090916", "20090918", "20090923")
PAPER_SESSION = "20090916"


def asset_path(session: str) -> str:
    return f"sub-Jenkins/sub-Jenkins_ses-{session}_behavior+ecephys.nwb"


def fetch_sessions(sessions, out: Path | None = None) -> dict:
    """Download ``sessions`` (dates) into ``out`` (default: the cache); the files and folder.

    Raises :class:`DataError`, saying how to fetch by hand, when the ``dandi`` client is
    missing or DANDI refuses.
    """
    from jenkins_env.resources import cache_dir

    out = out or cache_dir() / "dandi"
    by_hand = (
        f"to fetch by hand: pip install dandi, then for each session run "
        f"`dandi download dandi://DANDI/{DANDISET}/{asset_path(PAPER_SESSION)} -o {out}` "
        f"(sessions: {', '.join(JENKINS_SESSIONS)}); or download from "
        f"https://dandiarchive.org/dandiset/{DANDISET}"
    )
    try:
        from dandi.download import download
    except ImportError:
        raise DataError(f"the `dandi` client is not installed; {by_hand}") from None
    out.mkdir(parents=True, exist_ok=True)
    urls = [f"dandi://DANDI/{DANDISET}/{asset_path(s)}" for s in sessions]
    try:
        download(urls, out)
    except Exception as error:  # network and archive errors come in many types
        raise DataError(
            f"DANDI is not reachable or refused the download ({error}); {by_hand}"
        ) from error
    names = {Path(asset_path(s)).name for s in sessions}
    return {"downloaded": sorted(p for p in out.rglob("*.nwb") if p.name in names), "folder": out}
