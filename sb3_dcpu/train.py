"""``python -m sb3_dcpu.train``: rl_zoo3's ``train`` with DCPU registered (all of rl_zoo3's arguments)."""

from sb3_dcpu.zoo import run_zoo_script


def main() -> None:
    run_zoo_script("train", inference=False)


if __name__ == "__main__":
    main()
