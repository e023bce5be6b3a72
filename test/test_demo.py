import json

from p2r_ros.cli import main


def test_demo_generates_renders_and_runs_the_shipped_model(tmp_path, capsys):
    out = tmp_path / 'demo'
    assert main(['demo', '--out', str(out), '--sequences', '3', '--workers', '1', '--seed', '4']) == 0
    printed = capsys.readouterr().out
    assert '| target | interaction | predicted as' in printed
    for name in ('sample.png', 'layout.png'):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    layout = json.loads((out / 'layout.json').read_text())
    assert len(layout['samples']) == 10 and layout['classes'][0] == 'bed'
    assert (out / 'dataset' / 'card.md').is_file()
