"""Judge what Lichtblick's panels showed against what the bag or the live mission holds."""

from __future__ import annotations

import pathlib

# a console message is about us when it names one of these (topics, types, frames, the layout)
OURS = ('/payload/', '/swarm/', '/sim/', '/agent_', '/diagnostics', 'payload_msgs',
        'visualization_msgs', 'MarkerArray', 'TransformStamped', 'frame', 'Frame', 'layout',
        'schema', 'Schema', 'decode', 'deserializ', 'WebSocket', 'ws:')
COVER_SLACK = 1.0   # s: a plot covers the bag when it reaches this near both ends
STARTUP = 20.0      # wall s after a page load in which a warning of ours is not counted


def bag_facts(run_dir: pathlib.Path) -> dict:
    """Return what a bag holds that the judge needs: its sim-time span and event times."""
    from swarmlift_bags import bag
    path = bag.bag_path(run_dir)
    bag.require_finished(path)
    stamps, events = [], []
    with open(path, 'rb') as f, bag.reading(path):
        for _, channel, msg in bag.open_reader(f).iter_messages(
                topics=['/payload/state', '/sim/events']):
            (stamps if channel.topic == '/payload/state' else events).append(msg.log_time / 1e9)
    if not stamps:
        raise ValueError(f'{path}: no /payload/state in the bag')
    return {'bag': path, 'first': min(stamps), 'last': max(stamps), 'events': sorted(events)}


def panel_kinds(layout: dict) -> dict[str, str]:
    """Return each panel id of a layout with its kind (the id's part before '!')."""
    return {pid: pid.split('!')[0] for pid in layout['configById']}


def judge_shot(shot: dict, expect: dict) -> list[str]:
    """Return what is wrong with one shot; ``expect`` says what the data holds at its time."""
    bad = []
    for pid, p in shot['panels'].items():
        where = f"{shot['name']}: {pid}"
        if not p['found']:
            bad.append(f'{where}: the panel is not on the page')
            continue
        text = p.get('text', '')
        if p['kind'] == 'Plot':
            export = p.get('csv', {})
            series = export.get('series', {})
            if not export.get('rows'):
                bad.append(f"{where}: the plot has no data ({p.get('csv_error', 'empty export')})")
            for label, s in series.items():   # against time (an index plot: this message)
                late = expect['from'] is not None and s['first'] > expect['from'] + COVER_SLACK
                if late or s['last'] < expect['to'] - COVER_SLACK:
                    want = f"{expect['from']:.1f}-" if expect['from'] is not None else 'up to '
                    bad.append(f"{where}: {label} covers {s['first']:.1f}-{s['last']:.1f} s, "
                               f"not {want}{expect['to']:.1f} s")
        elif p['kind'] == '3D':
            if p.get('colours', 0) < expect['scene_colours']:
                bad.append(f"{where}: the scene shows nothing ({p.get('colours')} colours)")
        elif p['kind'] == 'DiagnosticSummary':
            if 'sim_node' not in text:
                bad.append(f'{where}: no sim status')
        elif p['kind'] == 'RawMessages' and not pid.endswith('!goals'):   # the events' panel
            if expect['events'] and 'kind' not in text:
                bad.append(f'{where}: no event shown though the bag has one by then')
        for err in p.get('settings_errors', []):
            bad.append(f'{where}: its settings mark an error: {err[:300]}')
        if 'Waiting for' in text and p['kind'] != 'RawMessages':
            bad.append(f'{where}: waiting for data')
    for m in shot['console']:
        # a warning while the app starts, before the first message of a topic, is no fault
        startup = m['type'] == 'warning' and m['at'] - shot['started'] < STARTUP
        if m['type'] in ('error', 'warning', 'pageerror') and not startup and \
                any(w in m['text'] for w in OURS):
            bad.append(f"{shot['name']}: console {m['type']}: {m['text'][:300]}")
    return bad
