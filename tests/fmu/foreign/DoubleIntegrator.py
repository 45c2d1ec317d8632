"""A third-party plant FMU (pythonfmu): a point mass with exactly the README's ports
``u_c_x..z`` (N, NEU) in, ``x, y, z, vx, vy, vz, m_true`` out, its own ``mass`` parameter and
nothing else of our plant (no payload, bias, disturbance, saturation, applied force).
Built by the tests with ``pythonfmu build -f DoubleIntegrator.py``."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class DoubleIntegrator(Fmi2Slave):
    author = "fomuav-link tests"
    description = "point mass: m x'' = u_c - m g e3 (semi-analytic step, NEU)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mass = 2.0
        self.g = 9.81
        for ax in "xyz":
            setattr(self, f"u_c_{ax}", 0.0)
            setattr(self, ax, 0.0)
            setattr(self, f"v{ax}", 0.0)
        self.m_true = self.mass
        self.register_variable(Real("mass", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for ax in "xyz":
            self.register_variable(Real(f"u_c_{ax}", causality=Fmi2Causality.input))
        for ax in "xyz":
            self.register_variable(Real(ax, causality=Fmi2Causality.output))
        for ax in "xyz":
            self.register_variable(Real(f"v{ax}", causality=Fmi2Causality.output))
        self.register_variable(Real("m_true", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        h = step_size
        for ax in "xyz":
            a = getattr(self, f"u_c_{ax}") / self.mass - (self.g if ax == "z" else 0.0)
            v = getattr(self, f"v{ax}")
            setattr(self, ax, getattr(self, ax) + h * v + 0.5 * h * h * a)
            setattr(self, f"v{ax}", v + h * a)
        self.m_true = self.mass
        return True
