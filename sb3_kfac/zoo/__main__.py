from sb3_kfac.zoo.cli import main

main()
