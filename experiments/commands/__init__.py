"""One module per `binpick` verb: NAME, HELP, add_arguments(parser) and run(args) -> exit code, each a thin
layer over library functions a Python user can call the same way."""

from binpick.experiments.commands import (
    bench,
    calibrate,
    datagen,
    evaluate,
    gallery,
    leaderboard,
    measure,
    proposers,
    render,
    report,
    rounds,
    scene,
    seeds,
    stats,
    suite,
    sweep,
    train,
    trials,
)

COMMANDS = (trials, datagen, evaluate, stats, measure, train, report, render, calibrate, gallery, bench,
            proposers, scene, sweep, suite, leaderboard, rounds, seeds)
