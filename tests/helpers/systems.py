"""Systems that several test modules run."""

from mdwrinkle.config.schema import system_from_dict

#: A small system whose circle is stable up to max_strain: fast, nothing fires.
SMALL = system_from_dict({
    "model": {"N": 24, "R0": 3.0, "J": 0.5},
    "protocol": {"delta": 1e-3, "max_strain": 0.03, "report_every": 4, "trajectory_every": 5,
                 "checkpoint_every": 7, "platform": "Reference"},
})

#: The finite-mode reading of the default system (bond normals, soft rungs): linear onset
#: s_c = 0.089 at n_c = 33; under the finite rate a first generation n ~ 70.
FINITE_MODE_MODEL = {"N": 200, "R0": 15.0, "a3": 0.3, "V1": 50.0, "V2": 2.0, "V3": 1.0, "J": 0.01,
                     "bending": "bond"}


def finite_rate(**protocol):
    """:data:`FINITE_MODE_MODEL` under explicit Euler at rate 1e-3, a look every 1e-3."""
    return system_from_dict({
        "model": FINITE_MODE_MODEL,
        "protocol": {"kind": "finite_rate", "scheme": "explicit", "rate": 1e-3, "delta": 1e-3,
                     "max_strain": 0.2,
                     "report_every": 5, "trajectory_every": 20, "checkpoint_every": 25,
                     "platform": "Reference", **protocol},
    })


def finite_rate_defaults(**protocol):
    """:data:`FINITE_MODE_MODEL` under the finite-rate protocol's own defaults (scheme,
    rate, delta) but for ``protocol``."""
    return system_from_dict({"model": FINITE_MODE_MODEL,
                             "protocol": {"kind": "finite_rate", "max_strain": 0.2,
                                          "platform": "Reference", **protocol}})
