"""The wind envelope as a figure: the highest dynamic pressure against the attitude."""

import numpy as np

from wdpr_hil.report.drawing import finish, new_figure, plot_values


def wind_envelope_figure(envelope, air_density_kg_m3):
    """A :class:`wdpr_hil.report.drawing.ReportFigure` of ``envelope``
    (:class:`wdpr_hil.design.wind_envelope.WindEnvelope`): q_max (Pa) against the swept
    angle (deg), the tunnel speed V = sqrt(2 q / rho) (m/s) on a second axis; points where
    the search limit was reached are marked (the envelope lies above them)."""
    fig, (ax,) = new_figure(height_in=3.6, time_axis=False)
    angle_deg = np.degrees(envelope.angles_rad)
    plot_values(ax, angle_deg, envelope.q_max_Pa, "wind_envelope.q_max_Pa", "o-",
                label=f"highest q with every wire {envelope.margin_N:g} N inside its limits")
    if envelope.limited.any():
        ax.plot(angle_deg[envelope.limited], envelope.q_max_Pa[envelope.limited], "^",
                color="tab:red", label=f"search limit {envelope.q_limit_Pa:g} Pa reached")
    ax.set_xlabel(f"{envelope.axis} (deg)")
    ax.set_ylabel("q (Pa)")
    ax.set_ylim(bottom=0.0)
    speed = ax.secondary_yaxis(
        "right", functions=(lambda q: np.sqrt(2.0 * np.maximum(q, 0.0) / air_density_kg_m3),
                            lambda v: 0.5 * air_density_kg_m3 * np.asarray(v) ** 2))
    speed.set_ylabel("tunnel speed (m/s)")
    return finish("wind_envelope", f"Wind envelope along {envelope.axis}",
                  f"Highest mean dynamic pressure (Pa) at each {envelope.axis} angle (deg) "
                  f"with the model held and every wire tension at least "
                  f"{envelope.margin_N:g} N inside its limits, at the peak q of the "
                  f"turbulence (gust factor {envelope.gust_factor:.3f}).", fig)
