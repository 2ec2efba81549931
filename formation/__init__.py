"""The bench itself: scenarios, runs, results, log tools, identification, benchmarks and the CLI.

Subpackages: ``scenario``, ``run``, ``results``, ``logs``, ``identify``, ``bench``, ``cli``.
This package wires the controller, the agent, the bridge and the plants together the way
the network would; it is the only one that imports all of them.
"""
