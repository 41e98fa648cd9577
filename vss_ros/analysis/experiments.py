"""What to record next: the recording that shows each cause best, and the one that tells two
causes apart (docs/model.md §1.7)."""
from __future__ import annotations

from vss_ros.analysis.output_error import PLACE

# what each cause acts through, and the recording that shows it best (docs/model.md §1.7)
EXPERIMENTS = {
    'backlash': 'slow, small reversals of q2 with the output free of the wall (a play is a '
                'dead band where the load changes sign)',
    'coulomb_friction': 'a slow motion with the output free of the wall (dry friction holds '
                        'the output still where a damper lets it creep)',
    'sensor_delay': 'a faster motion (2 to 3 Hz: a delay grows with the speed)',
    'belt_damping': 'a faster motion at the highest Kvsa against the stiff wall',
    'spring_saturation': 'larger deflections (a larger amplitude against the stiff wall)',
    'hunt_crossley': 'a shallow and a deep press on the wall (a nonlinear wall changes its '
                     'stiffness with the depth)',
    'rig.spring_stiffness': 'recordings over a wider Kvsa range (as low and as high as the '
                            'pivot allows: the spring constant scales the stiffness law, the '
                            'pivot travel bends it)',
    'rig.pivot_travel': 'recordings over a wider Kvsa range (as low and as high as the pivot '
                        'allows: the pivot travel bends the stiffness law, the spring '
                        'constant scales it)',
    'rig.belt_stiffness': "a recording at the highest Kvsa (the belt's share of the "
                          'compliance grows with Kvsa)',
    'rig.lever_length': 'a recording against a wall of known stiffness (--wall-stiffness), '
                        'or one with the output free of the wall (the lever acts only '
                        'through the wall)',
    'rig.output_inertia': "a faster motion with the output free of the wall (the inertia's "
                          'torque grows with the square of the frequency)',
    'rig.output_damping': 'a faster motion with the output free of the wall (the damping '
                          'grows with the speed)',
    PLACE: "a slow approach to the wall (the output stops following q2's free motion where "
           'the wall is)',
}
PAIR_EXPERIMENTS = {
    frozenset(('backlash', 'rig.belt_stiffness')):
        'slow, small reversals of q2 with the output free of the wall: a play leaves a dead '
        'band of its width where the load changes sign, a soft belt does not',
    frozenset(('rig.spring_stiffness', 'rig.pivot_travel')):
        EXPERIMENTS['rig.spring_stiffness'],
    **{frozenset((PLACE, c)): EXPERIMENTS[PLACE] + ', and free motions at several Kvsa (the '
       'spring, pivot and belt set the output without the wall; the lever acts only through '
       'it)' for c in ('rig.spring_stiffness', 'rig.pivot_travel', 'rig.belt_stiffness',
                       'rig.lever_length')},
    frozenset(('rig.output_inertia', 'rig.output_damping')):
        "a free motion at two speeds (the inertia's torque grows with the square of the "
        "frequency, the damping's with the frequency)",
}


def next_experiment(causes: list[str]) -> str:
    """What to record to tell ``causes`` apart ('' for one cause)."""
    if len(causes) < 2:
        return ''
    parts, covered = [], set()
    # the recordings that tell a pair apart, then each other cause's own (once each)
    for i, a in enumerate(causes):
        for b in causes[i + 1:]:
            text = PAIR_EXPERIMENTS.get(frozenset((a, b)))
            if text:
                covered |= {a, b}
                if text not in parts:
                    parts.append(text)
    for c in causes:
        text = EXPERIMENTS.get(c)
        if c not in covered and text and text not in parts:
            parts.append(text)
    return (f'cannot tell {" from ".join(causes)} on these recordings; record '
            + '; and '.join(parts))
