"""Acceptance data: Tables 2, 4 and 5 of the dissertation, as printed (units of the tables),
with the corrections of docs/errata.md marked where applied.

Table 2 columns: T_F (s), rho (deg), L_h (m), X_max (m), Z_max (m), theta_p,max (deg),
J_l, J_theta, J_l+theta (m).  T_beat and both T_n columns are omitted (docs/errata.md#e18:
the T_n column is not the natural period).

Tables 4/5 per run: W scheme label, rho (deg), payload height above the hinges (m),
excitation, max cable tension (kN; "MT" in the table is kN, docs/errata.md#e4), jib
torque max (1e5 N m), hoist rate max (m/s), luff rate max (deg/s), power max (kW),
J_rate (m/s), J_power (kW), J_L+theta (m).  Runs 31-34 print one row per crane; the
others one value (docs/errata.md#e5: the larger of the two cranes).
"""

from __future__ import annotations

# (T_F, rho, L_h, X_max, Z_max, theta_max_deg, J_l, J_theta, J_l_theta)
TABLE2 = [
    (8.75, -15.0, 14.8992, 0.7318, 0.0146, 0.8090, 0.3019, 0.1426, 0.3361),
    (8.75, -10.0, 16.0810, 1.0528, 0.0294, 0.8034, 0.4203, 0.1359, 0.4430),
    (8.75, -5.0, 17.4431, 2.1522, 0.1224, 0.8626, 0.8320, 0.1396, 0.8440),
    (8.75, 0.0, 19.0000, 9.9762, 2.8919, 0.0, 3.3036, 0.0, 3.3036),
    (8.75, 5.0, 20.7613, 2.5425, 0.1710, 1.1145, 0.9726, 0.1779, 0.9891),
    (8.75, 10.0, 22.7291, 1.5465, 0.0632, 1.3915, 0.5854, 0.2215, 0.6270),
    # Table 2 prints L_h = 24.0000 here; the geometry gives 24.8961 (docs/errata.md#e18)
    (8.75, 15.0, 24.8961, 1.1845, 0.0381, 1.6473, 0.5004, 0.2929, 0.5814),
    (8.05, -10.0, 16.0810, 6.1147, 1.2200, 5.3902, 2.6866, 0.9503, 2.8500),
    (8.05, -7.5, 16.7385, 6.1064, 1.2244, 4.1549, 2.7274, 0.7446, 2.8275),
    (8.05, -5.0, 17.4431, 2.7063, 0.2297, 1.1860, 1.0166, 0.1854, 1.0337),
    (8.05, -2.5, 18.1964, 1.5759, 0.0776, 0.3508, 0.6197, 0.0579, 0.6226),
    (8.05, -1.0, 18.6725, 1.2638, 0.0499, 0.1140, 0.5373, 0.0204, 0.5377),
    (8.05, 0.0, 19.0000, 1.1187, 0.0391, 0.0, 0.4581, 0.0, 0.4581),
    (8.05, 1.0, 19.3357, 1.0068, 0.0317, 0.0924, 0.3867, 0.0150, 0.3870),
    (8.05, 2.5, 19.8548, 0.8814, 0.0243, 0.2048, 0.3185, 0.0315, 0.3203),
    (8.05, 5.0, 20.7613, 0.7414, 0.0173, 0.3518, 0.2824, 0.0572, 0.2888),
    (8.05, 10.0, 22.7291, 0.5755, 0.0106, 0.5690, 0.2423, 0.1025, 0.2646),
    (8.05, 15.0, 24.8961, 0.5238, 0.0090, 0.7984, 0.2207, 0.1443, 0.2659),
    (8.05, 20.0, 27.2444, 0.5614, 0.0106, 1.1502, 0.2358, 0.2066, 0.3162),
    (8.05, 25.0, 29.7461, 0.7707, 0.0203, 1.9412, 0.2803, 0.3012, 0.4150),
    (8.05, 30.0, 32.3645, 2.1866, 0.1686, 6.3839, 0.9448, 1.1481, 1.4886),
    (8.05, 35.0, 35.0573, 1.6447, 0.0970, 5.2020, 0.6359, 0.8420, 1.0582),
    (8.05, 40.0, 37.7784, 0.5612, 0.0115, 1.8494, 0.2302, 0.3242, 0.4021),
    (8.05, 45.0, 40.4813, 0.3337, 0.0042, 1.1161, 0.1386, 0.2022, 0.2507),
    (8.05, 50.0, 43.1204, 0.2376, 0.0022, 0.7834, 0.1004, 0.1462, 0.1835),
]
TABLE2_FIELDS = ("T_F", "rho_deg", "L_h", "X_max", "Z_max", "theta_max_deg", "J_l", "J_theta", "J_l_theta")
#: Rows that cannot be reproduced (docs/errata.md#e18: a nonlinear resonance whose X_max
#: depends on details the text does not give).
TABLE2_NOT_REPRODUCIBLE = {(8.05, -10.0)}

# Excitations of Table 4.  S: surge 1 m / 8.75 s, H: heave 1 m / 10 s, P: pitch 5 deg / 7 s.
S, H, P = ("surge", 1.0, 8.75), ("heave", 1.0, 10.0), ("pitch", 5.0, 7.0)

# name: (W label, rho_deg, height_m, excitation list, tension_kN (one, or [c1, c2]))
TABLE4 = {
    "Run03": ("Power", 10, 5, [S], 9.9715),
    "Run04": ("Power", 10, 5, [H], 10.031),
    "Run05": ("Power", 10, 5, [("pitch", 5.0, 12.0)], 9.9668),
    "Run06": ("Identity", 10, 5, [S], 9.9737),
    "Run07": ("Identity", 0, 5, [S], 9.8112),
    "Run08": ("Coord. Balance", 10, 5, [S], 9.9735),
    "Run08A": ("Coord. Balance", 10, 5, [S], 10.43),
    "Run07J": ("Identity", 0, 5, [("surge", 0.1, 8.75)], 9.81),
    "Run08J": ("Identity", 0, 5, [("surge", 0.25, 8.75)], 9.8101),
    "Run09J": ("Identity", 0, 5, [("surge", 0.5, 8.75)], 9.8104),
    "Run10J": ("Identity", 0, 5, [("surge", 1.0, 8.75)], 9.8116),
    "Run11J": ("Identity", 0, 5, [("surge", 1.5, 8.75)], 9.8138),
    "Run12J": ("Identity", 0, -10, [("surge", 1.5, 8.75)], 9.8128),
    "Run13J": ("Identity", 10, -10, [("surge", 1.5, 8.75)], 9.9757),
    "Run14J": ("Identity", 10, 5, [("surge", 1.5, 8.75)], 9.9962),
    "Run15J": ("Identity", 10, 5, [S], 9.9802),
    "Run16J": ("Identity", 5, 5, [S], 9.8593),
    "Run17J": ("Identity", 0, 5, [S], 9.8116),
    "Run18J": ("Identity", -5, 5, [S], 9.8588),
    "Run19J": ("Identity", -10, 5, [S], 9.9781),
    "Run20J": ("Identity", -10, 5, [H], 9.9985),
    "Run21J": ("Identity", 0, 5, [H], 9.856),
    "Run22J": ("Identity", 10, 5, [H], 10.034),
    "Run23J": ("Identity", -10, 5, [P], 10.033),
    "Run24J": ("Identity", 0, 5, [P], 9.8572),
    "Run25J": ("Identity", 10, 5, [P], 10.001),
    "Run26J": ("Identity", -10, 5, [S, H], 10.014),
    "Run27J": ("Identity", 0, 5, [S, P], 9.8726),
    "Run28J": ("Identity", 10, 5, [S, H, P], 10.157),
    "Run29J": ("Identity", 20, -10, [H, P], 10.583),
    "Run30J": ("Identity", 0, -10, [S, H, P], 9.8924),
    "Run31": ("Jib1-off", 10, 5, [S], [10.046, 10.049]),
    # Run32 reproduces with a 12 s pitch period, not 7 s (docs/errata.md#e19)
    "Run32": ("Jib1-off", 10, 5, [S, H, ("pitch", 5.0, 12.0)], [10.483, 10.487]),
    "Run33": ("Hoist2-off", 10, 5, [S, H, P], [10.662, 10.641]),
    "Run34": ("Jib2-slo", 10, 5, [S, H, P], [10.293, 10.282]),
    "Run35": ("FP", 10, 5, [S, H, P], 10.302),
    "Run36": ("Identity", -10, 5, [S, H, P], 10.053),
    "Run37": ("Identity", 0, 5, [S, H, P], 9.8926),
    "Run38": ("Identity", 20, 5, [S, H, P], 10.704),
}

# name: (torque_max 1e5 N m, hoist_rate_max m/s, luff_rate_max deg/s, power_max kW,
#        J_rate m/s, J_power kW, J_L+theta m); per-crane entries as [c1, c2]
TABLE5 = {
    "Run03": (2.8959, 0.6144, 1.7311, 5.6329, 1.0551, 2.052, 0.0192),
    "Run04": (1.5364, 0.3568, 0.6126, 4.6213, 0.4509, 2.8123, 0.0016),
    "Run05": (1.8942, 1.9320, 3.3470, 6.3666, 2.3773, 3.2447, 0.0121),
    "Run06": (2.8502, 0.6152, 1.736, 5.3049, 1.0553, 1.7697, 0.0191),
    "Run07": (2.8056, 0.7186, 1.7191, 5.3046, 1.1025, 1.8321, 0.0318),
    "Run08": (2.8543, 0.615, 1.7354, 5.3344, 1.0553, 1.7951, 0.0191),
    "Run08A": (2.822, 0.6573, 1.9013, 4.8704, 1.0122, 1.7995, 0.9379),
    "Run07J": (1.3264, 0.0808, 0.1929, 0.2751, 0.1109, 0.165, 0.0032),
    "Run08J": (1.5493, 0.202, 0.4822, 0.7761, 0.2773, 0.4111, 0.0079),
    "Run09J": (1.9182, 0.404, 0.9645, 1.9341, 0.5548, 0.8511, 0.0159),
    "Run10J": (2.6472, 0.8082, 1.9296, 5.5466, 1.1106, 2.4631, 0.0319),
    "Run11J": (3.3658, 1.2127, 2.8961, 10.902, 1.6684, 5.1543, 0.0481),
    "Run12J": (3.2886, 1.2123, 2.8995, 10.257, 1.6651, 4.8017, 0.0068),
    "Run13J": (2.9982, 0.8307, 2.6662, 8.9325, 1.3938, 4.1267, 0.0061),
    "Run14J": (3.3859, 1.0571, 2.9172, 10.69, 1.5966, 4.9856, 0.0308),
    "Run15J": (2.6849, 0.7046, 1.9419, 5.4743, 1.0639, 2.406, 0.0196),
    "Run16J": (2.6765, 0.766, 1.9555, 5.5825, 1.0963, 2.4593, 0.0262),
    "Run17J": (2.6472, 0.8082, 1.9296, 5.5466, 1.1106, 2.4631, 0.0319),
    "Run18J": (2.5982, 0.8381, 1.8902, 5.3777, 1.1078, 2.3997, 0.0276),
    "Run19J": (2.5314, 0.8495, 1.8234, 5.1765, 1.0909, 2.307, 0.0144),
    "Run20J": (1.5043, 0.3472, 0.6834, 4.4318, 0.4725, 2.6308, 0.0016),
    "Run21J": (1.5465, 0.3362, 0.6974, 3.9837, 0.4719, 2.3285, 0.0016),
    "Run22J": (1.5768, 0.3247, 0.6877, 3.7861, 0.4615, 2.2094, 0.0016),
    "Run23J": (4.0459, 2.5668, 3.974, 9.1535, 2.711, 3.4909, 0.0302),
    "Run24J": (2.9436, 3.106, 5.1799, 18.865, 3.423, 5.621, 0.0205),
    "Run25J": (3.9231, 3.6257, 6.4734, 36.66, 4.1725, 11.317, 0.0199),
    # Run26J, Run27J, Run29J: J_L+theta as printed, most likely copied from Run36/37/38
    # (TABLE5_JLT_COPIED_FROM)
    "Run26J": (2.6429, 1.1946, 2.5012, 9.0305, 1.2429, 3.306, 0.0709),
    "Run27J": (3.5466, 4.0103, 7.3853, 35.878, 3.7013, 9.7744, 0.0790),
    "Run28J": (4.24, 4.5996, 8.8878, 53.81, 4.459, 15.061, 0.0871),
    "Run29J": (4.6067, 4.0027, 8.0896, 49.469, 4.5746, 14.612, 0.0987),
    "Run30J": (3.436, 4.0991, 7.4766, 31.816, 3.7261, 8.2852, 0.0920),
    "Run31": ([1.2811, 3.3953], [0.1276, 1.3607], [0.0022, 3.4549], 25.601, 1.5328, 13.703, 0.0389),
    "Run32": ([3.042, 4.5936], [1.2182, 4.8177], [0.0082, 10.5221], 98.093, 3.4892, 29.61, 0.1313),
    "Run33": ([11.725, 7.328], [8.1575, 0.0], [18.1554, 3.8158], 300.07, 6.6789, 92.809, 0.2009),
    "Run34": ([5.3324, 3.9379], [5.5521, 2.8336], [11.2214, 5.0522], 95.658, 4.7478, 27.486, 0.0952),
    # Table 5 prints 7.3244 kW; Section V.B.1 says 73.2 kW (docs/errata.md#e20)
    "Run35": (4.8591, 4.9578, 10.5699, 73.244, 4.6566, 20.784, 0.1117),
    "Run36": (4.3839, 3.7393, 6.3655, 29.313, 3.0854, 7.0242, 0.0709),
    "Run37": (3.627, 4.2092, 7.6314, 37.599, 3.7576, 10.015, 0.0790),
    "Run38": (4.1588, 4.1689, 9.4508, 50.542, 4.6846, 16.83, 0.0987),
}
#: Table 5 prints for Run26J/27J/29J exactly the J_L+theta of Run36/37/38 while every
#: other column differs -- most likely a copy error (Run26J has no pitch, so no frame
#: convention can change it; docs/errata.md#e21); row -> the row its J_L+theta was copied
#: from.  The report flags these rows and compares the printed value with ours for the row
#: copied from.
TABLE5_JLT_COPIED_FROM = {"Run26J": "Run36", "Run27J": "Run37", "Run29J": "Run38"}
#: Run38 does not reproduce with the payload 5 m above deck (ours: peak hoist rate 15 %,
#: J_power 29 % off; docs/errata.md#e19); left out of the report's summary statements.
TABLE4_NOT_REPRODUCIBLE = {"Run38"}
TABLE5_FIELDS = ("torque_max_1e5Nm", "hoist_rate_max", "luff_rate_max_deg_s", "power_max_kW",
                 "J_rate", "J_power_kW", "J_L_theta")

#: Input "calibration" values of Section VI.A (J_L+theta of the ship motion itself), m;
#: the pitch value 0.0227 m is left out (docs/errata.md#e22).
CALIBRATION = {"heave": 0.6207, "combined": 0.9412}

#: Runs whose Table 5 values the default test run asserts (see the issue).
ASSERTED_RUNS = ("Run06", "Run07", "Run07J", "Run10J", "Run21J", "Run24J", "Run31", "Run33")
