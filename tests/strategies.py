"""Hypothesis strategies: random valid actuators and angles inside their reachable range."""


from hypothesis import strategies as st

from kitune.symbolic import ActuatorParams, Dynamics, Geometry, Muscle, Payload
from kitune.symbolic.statics import reachable_range


@st.composite
def actuators(draw, gravity=None):
    """A valid ActuatorParams; ``gravity`` None draws it on or off, else fixes it [m/s^2]."""
    a = draw(st.floats(0.2, 0.8))
    b = a * draw(st.floats(0.05, 0.4))
    r = draw(st.floats(0.01, 0.05))
    biceps = Muscle(l0=(a + b) * draw(st.floats(0.5, 1.0)), f_max=draw(st.floats(200, 3000)),
                    eps_max=draw(st.floats(0.15, 0.35)), section="biceps")
    triceps = Muscle(l0=draw(st.floats(0.2, 0.8)), f_max=draw(st.floats(200, 3000)),
                     eps_max=draw(st.floats(0.15, 0.35)), section="triceps")
    g = draw(st.sampled_from([0.0, 9.81])) if gravity is None else gravity
    dynamics = Dynamics(inertia=draw(st.floats(0.01, 0.5)), viscous=draw(st.floats(0.5, 200)),
                        mass=draw(st.floats(0.0, 2.0)), l_g=draw(st.floats(0.05, 0.4)),
                        gravity=g, mount_deg=draw(st.floats(-90.0, 90.0)))
    payload = Payload(mass_max=draw(st.floats(0.0, 1.0)), distance=draw(st.floats(0.1, 0.6)))
    return ActuatorParams(Geometry(a=a, b=b, r=r), biceps, triceps, dynamics, payload)


@st.composite
def operating_points(draw, gravity=None):
    """(params, theta [rad]) with θ in 3 % .. 97 % of the reachable range."""
    params = draw(actuators(gravity))
    theta_max = reachable_range(params).theta_max
    theta = theta_max * draw(st.floats(0.03, 0.97))
    return params, theta


def angle_grid(params, n=25):
    """n angles spread over 2 % .. 98 % of the reachable range [rad]."""
    theta_max = reachable_range(params).theta_max
    return [theta_max * (0.02 + 0.96 * k / (n - 1)) for k in range(n)]


__all__ = ["actuators", "operating_points", "angle_grid", "random_actuators"]


def random_actuators(rng, n):
    """n valid actuators drawn with numpy over the same ranges as ``actuators``."""
    out = []
    for _ in range(n):
        a = rng.uniform(0.2, 0.8)
        b = a * rng.uniform(0.05, 0.4)
        biceps = Muscle(l0=(a + b) * rng.uniform(0.5, 1.0), f_max=rng.uniform(200, 3000),
                        eps_max=rng.uniform(0.15, 0.35))
        triceps = Muscle(l0=rng.uniform(0.2, 0.8), f_max=rng.uniform(200, 3000),
                         eps_max=rng.uniform(0.15, 0.35))
        dynamics = Dynamics(inertia=10 ** rng.uniform(-2, 0), viscous=10 ** rng.uniform(-1, 2.3),
                            mass=rng.uniform(0, 2), l_g=rng.uniform(0.05, 0.4),
                            gravity=float(rng.choice([0.0, 9.81])),
                            mount_deg=rng.uniform(-90, 90))
        out.append(ActuatorParams(Geometry(a=a, b=b, r=rng.uniform(0.01, 0.05)), biceps, triceps,
                                  dynamics, Payload(mass_max=1.0, distance=rng.uniform(0.1, 0.6))))
    return out
