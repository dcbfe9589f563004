# ISO 8608 class C road at 20 m/s from the ISO PSD Gd(n) = Gd(n0) (n/n0)^-2 (harmonic superposition).
profile: iso_psd
duration: 20.0
seed: 1
