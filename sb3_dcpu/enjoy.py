"""``python -m sb3_dcpu.enjoy``: rl_zoo3's ``enjoy`` with DCPU registered (all of rl_zoo3's arguments)."""

from sb3_dcpu.zoo import run_zoo_script


def main() -> None:
    run_zoo_script("enjoy", inference=True)


if __name__ == "__main__":
    main()
