"""Proposals: the scene context."""

import dataclasses

import torch
from hand_made import synthetic_batch

from p2r_ros.model import P2RNet, P2RNetConfig


def test_scene_context_starts_at_zero_then_adds_a_translation_free_window_vector():
    config = P2RNetConfig.from_preset('small')
    assert config.scene_context and not P2RNetConfig.from_preset('paper').scene_context
    torch.manual_seed(5)
    plain = P2RNet(dataclasses.replace(config, scene_context=False)).eval()
    scene = P2RNet(config).eval()
    missing, unexpected = scene.load_state_dict(plain.state_dict(), strict=False)
    assert sorted(missing) == ['scene.0.bias', 'scene.0.weight', 'scene.2.bias', 'scene.2.weight']
    assert not unexpected
    joints = synthetic_batch(config.num_frames, count=2)[0]
    with torch.no_grad():
        # The zero start: weights from before the scene context compute what they did.
        torch.testing.assert_close(scene.encode(joints).class_logits, plain.encode(joints).class_logits,
                                   rtol=0, atol=0)
        scene.scene[2].weight.normal_(0.0, 0.1)
        moved = scene.encode(joints)
        shifted = scene.encode(joints + torch.tensor([1.5, -2.0, 0.0]))
        before = plain.encode(joints)
    assert (moved.class_logits - before.class_logits).abs().amax() > 1e-3
    torch.testing.assert_close(shifted.class_logits, moved.class_logits, rtol=0, atol=1e-4)
