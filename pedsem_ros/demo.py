"""``pedsem demo`` (what ``make demo`` runs): the bundled demo data, end to end, through ``pedsem replay``.

1. ``bags/demo_campus``, the bundled 150 s sensor-level drive, is replayed through the whole
   chain (detection to semantic map) into ``<out>/demo_campus``.
2. A 10-hour track-level collection of the same campus goes through learner and mapper into
   ``<out>/campus_tracks_10h``: the paper's scale and beyond, which one short drive cannot give.
   It is generated once (deterministic, seed 7, about 15 s) into the git-ignored
   ``bags/generated/`` and reused from then on.

Each output folder holds the semantic layers, the picture and ``report.md``; ``<out>/summary.md``
puts the two reports side by side.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

__all__ = ['DemoError', 'run_demo', 'TRACK_DEMO']


class DemoError(RuntimeError):
    """The demo data is missing or a replay failed."""


#: The generated track-level collection: (folder name, world, hours, seed).
TRACK_DEMO = ('campus_tracks_10h', 'campus', 10.0, 7)


def _bags_dir(bags: Path | None) -> Path:
    if bags is not None:
        return Path(bags)
    return Path(__file__).resolve().parents[1] / 'bags'


def ensure_track_collection(bags: Path, log=print) -> Path:
    """The generated track-level dataset, made only if it is not there yet."""
    name, world, hours, seed = TRACK_DEMO
    root = bags / 'generated' / name
    if (root / 'bag' / 'metadata.yaml').exists() and (root / 'prior' / 'road_map.yaml').exists():
        log(f'pedsem demo: reusing {root}')
        return root
    from .sim.track_level import generate_track_dataset
    log(f'pedsem demo: generating {hours:g} h of completed tracks into {root} (once)')
    started = time.monotonic()
    generate_track_dataset(world, root, duration_s=hours * 3600.0, seed=seed, overwrite=True)
    log(f'pedsem demo: generated in {time.monotonic() - started:.1f} s')
    return root


def run_demo(out: Path, bags: Path | None = None, log=print) -> int:
    """Replay both demo datasets into ``out``; returns the exit status."""
    from .replay.inputs import ReplayInputError
    from .replay.session import ReplayOptions, ReplaySession, ReplayStall
    bags = _bags_dir(bags)
    sensor = bags / 'demo_campus'
    if not (sensor / 'bag' / 'metadata.yaml').exists():
        raise DemoError(f'the bundled demo dataset is missing: {sensor} (see bags/README.md to regenerate it)')
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = [('demo_campus', sensor), (TRACK_DEMO[0], ensure_track_collection(bags, log))]
    reports = {}
    for name, dataset in runs:
        log(f'pedsem demo: replaying {dataset / "bag"} -> {out / name}')
        options = ReplayOptions(bags=[dataset / 'bag'], out=out / name, progress=sys.stderr.isatty())
        try:
            reports[name] = ReplaySession(options, log=log).run()
        except (ReplayInputError, ReplayStall) as err:
            raise DemoError(f'replay of {dataset} failed: {err}') from err
    lines = ['# pedsem demo', '']
    for name, _ in runs:
        body = (out / name / 'report.md').read_text().split('\n', 2)[-1].strip().replace('\n## ', '\n### ')
        lines += [f'## {name}', '', body, '',
                  f'Picture: `{name}/semantic_map.png`', '']
    (out / 'summary.md').write_text('\n'.join(lines))
    log(f'pedsem demo: done; see {out / "summary.md"} and {out}/*/semantic_map.png')
    return 0
