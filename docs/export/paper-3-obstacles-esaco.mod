MODULE paper_3_obstacles_esaco
    ! Written by `esaco export`: the joint motion of one ESACO plan for an ABB IRB 120.
    ! Axis angles in degrees (ABB convention), converted from the paper's D-H angles by
    ! axis_i = sign_i * (q_i - zero_i), zero = [0, 90, 0, 0, 0, 0], sign = [1, -1, -1, 1, -1, 1].
    ! Each MoveAbsJ lasts the time \T of that move in the timed trajectory; its speeddata
    ! is the TCP speed of the move (mm/s). The TCP positions (mm, base frame) of the
    ! paper's arm model follow each target as comments.
    ! scenario paper-3-obstacles, esaco seed 1, path 27.836953 cm, duration 0.932647 s
    PERS tooldata esacoGripper := [TRUE, [[0, 0, 100], [1, 0, 0, 0]], [0.5, [0, 0, 50], [1, 0, 0, 0], 0, 0, 0]];
    CONST jointtarget jt0 := [[-13.3925, 51.6474, 58.7913, 0, -20.4386, -103.3925], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0 s, TCP [210, -50, 10]
    CONST jointtarget jt1 := [[-13.4709, 51.4883, 58.8344, 0, -20.3227, -103.4709], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.01995 s, TCP [210.09, -50.32, 10.52]
    CONST jointtarget jt2 := [[-13.705, 51.0109, 58.9619, 0, -19.9728, -103.705], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.039899 s, TCP [210.35, -51.3, 12.08]
    CONST jointtarget jt3 := [[-14.0922, 50.2152, 59.1679, 0, -19.3831, -104.0922], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.059849 s, TCP [210.78, -52.91, 14.68]
    CONST jointtarget jt4 := [[-14.6281, 49.1012, 59.4426, 0, -18.5438, -104.6281], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.079799 s, TCP [211.38, -55.17, 18.31]
    CONST jointtarget jt5 := [[-15.307, 47.6689, 59.7723, 0, -17.4412, -105.307], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.099748 s, TCP [212.16, -58.07, 22.97]
    CONST jointtarget jt6 := [[-16.1225, 45.9182, 60.1396, 0, -16.0578, -106.1225], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.119698 s, TCP [213.1, -61.6, 28.64]
    CONST jointtarget jt7 := [[-16.9311, 44.1516, 60.4704, 0, -14.622, -106.9311], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.139648 s, TCP [214.06, -65.16, 34.37]
    CONST jointtarget jt8 := [[-17.5844, 42.703, 60.7117, 0, -13.4147, -107.5844], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.159597 s, TCP [214.84, -68.09, 39.07]
    CONST jointtarget jt9 := [[-18.0633, 41.5373, 60.841, 0, -12.3784, -108.0633], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.179547 s, TCP [215.76, -70.37, 42.86]
    CONST jointtarget jt10 := [[-18.317, 40.355, 60.701, 0, -11.0561, -108.317], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.204484 s, TCP [218.33, -72.28, 46.76]
    CONST jointtarget jt11 := [[-18.3615, 39.6196, 60.4763, 0, -10.0959, -108.3615], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.219446 s, TCP [220.76, -73.27, 49.26]
    CONST jointtarget jt12 := [[-18.4286, 38.4942, 60.0979, 0, -8.5922, -108.4286], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.239396 s, TCP [224.59, -74.84, 53.2]
    CONST jointtarget jt13 := [[-18.3927, 37.3889, 59.6316, 0, -7.0205, -108.3927], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.264333 s, TCP [228.92, -76.12, 57.26]
    CONST jointtarget jt14 := [[-18.2045, 36.735, 59.2436, 0, -5.9786, -108.2045], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.279295 s, TCP [232.25, -76.38, 59.81]
    CONST jointtarget jt15 := [[-17.9708, 35.9393, 58.7307, 0, -4.67, -107.9708], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.294258 s, TCP [236.49, -76.71, 63.04]
    CONST jointtarget jt16 := [[-17.6955, 35.018, 58.075, 0, -3.093, -107.6955], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.30922 s, TCP [241.68, -77.11, 66.99]
    CONST jointtarget jt17 := [[-17.3817, 33.9941, 57.2546, 0, -1.2487, -107.3817], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.324182 s, TCP [247.85, -77.59, 71.7]
    CONST jointtarget jt18 := [[-16.8072, 32.21, 55.5271, 0, 2.2629, -106.8072], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.349119 s, TCP [259.95, -78.52, 80.92]
    CONST jointtarget jt19 := [[-16.4982, 31.3106, 54.4629, 0, 4.2265, -106.4982], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.364082 s, TCP [266.93, -79.06, 86.23]
    CONST jointtarget jt20 := [[-16.236, 30.5872, 53.477, 0, 5.9358, -106.236], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.379044 s, TCP [273.13, -79.54, 90.96]
    CONST jointtarget jt21 := [[-16.0197, 30.0214, 52.602, 0, 7.3767, -106.0197], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.394006 s, TCP [278.45, -79.95, 95.01]
    CONST jointtarget jt22 := [[-15.8468, 29.5912, 51.8596, 0, 8.5492, -105.8468], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.408968 s, TCP [282.84, -80.29, 98.36]
    CONST jointtarget jt23 := [[-15.5687, 29.0519, 50.7476, 0, 10.2005, -105.5687], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.433905 s, TCP [289.27, -80.6, 103.11]
    CONST jointtarget jt24 := [[-15.2326, 28.6004, 49.542, 0, 11.8576, -105.2326], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.453855 s, TCP [296.08, -80.62, 107.9]
    CONST jointtarget jt25 := [[-14.8386, 28.1388, 48.0184, 0, 13.8429, -104.8386], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.473805 s, TCP [304.4, -80.65, 113.75]
    CONST jointtarget jt26 := [[-14.3261, 27.6546, 45.8296, 0, 16.5158, -104.3261], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.498742 s, TCP [315.91, -80.68, 121.83]
    CONST jointtarget jt27 := [[-14.0823, 27.4755, 44.6972, 0, 17.8273, -104.0823], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.513704 s, TCP [321.68, -80.69, 125.88]
    CONST jointtarget jt28 := [[-13.8868, 27.3581, 43.7437, 0, 18.8982, -103.8868], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.528666 s, TCP [326.45, -80.71, 129.23]
    CONST jointtarget jt29 := [[-13.6903, 27.2672, 42.7505, 0, 19.9823, -103.6903], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.548616 s, TCP [331.34, -80.71, 132.65]
    CONST jointtarget jt30 := [[-13.5302, 27.2519, 42.0739, 0, 20.6743, -103.5302], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.568566 s, TCP [334.66, -80.53, 134.79]
    CONST jointtarget jt31 := [[-13.3846, 27.3686, 41.5268, 0, 21.1046, -103.3846], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.593503 s, TCP [337.31, -80.26, 135.86]
    CONST jointtarget jt32 := [[-13.2018, 27.7398, 40.8891, 0, 21.3711, -103.2018], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.613452 s, TCP [340.34, -79.84, 135.85]
    CONST jointtarget jt33 := [[-12.9347, 28.2957, 39.9337, 0, 21.7707, -102.9347], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.633402 s, TCP [344.84, -79.2, 135.83]
    CONST jointtarget jt34 := [[-12.5911, 29.0337, 38.66, 0, 22.3063, -102.5911], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.653352 s, TCP [350.81, -78.36, 135.81]
    CONST jointtarget jt35 := [[-12.1807, 29.9517, 37.0682, 0, 22.9801, -102.1807], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.673301 s, TCP [358.19, -77.32, 135.77]
    CONST jointtarget jt36 := [[-11.7141, 31.0472, 35.1582, 0, 23.7947, -101.7141], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.693251 s, TCP [366.94, -76.08, 135.74]
    CONST jointtarget jt37 := [[-11.1068, 32.5645, 32.4953, 0, 24.9402, -101.1068], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.718188 s, TCP [378.93, -74.39, 135.68]
    CONST jointtarget jt38 := [[-10.7142, 33.6066, 30.6556, 0, 25.7377, -100.7142], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.738138 s, TCP [387.09, -73.24, 135.65]
    CONST jointtarget jt39 := [[-10.4049, 34.4651, 29.1341, 0, 26.4008, -100.4049], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.758088 s, TCP [393.74, -72.3, 135.62]
    CONST jointtarget jt40 := [[-10.1695, 35.1419, 27.9307, 0, 26.9274, -100.1695], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.778037 s, TCP [398.96, -71.56, 135.6]
    CONST jointtarget jt41 := [[-10.0018, 35.6688, 27.0452, 0, 27.2861, -100.0018], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.797987 s, TCP [402.75, -71.03, 135.39]
    CONST jointtarget jt42 := [[-9.8968, 36.0513, 26.4766, 0, 27.4721, -99.8968], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.817937 s, TCP [405.16, -70.69, 134.96]
    CONST jointtarget jt43 := [[-9.8558, 36.3044, 26.2437, 0, 27.4519, -99.8558], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.832899 s, TCP [406.11, -70.55, 134.16]
    CONST jointtarget jt44 := [[-9.8234, 36.8317, 26.0309, 0, 27.1374, -99.8234], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.852849 s, TCP [406.86, -70.45, 131.5]
    CONST jointtarget jt45 := [[-9.7362, 38.2998, 25.4251, 0, 26.2752, -99.7362], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.88776 s, TCP [408.89, -70.16, 124.07]
    CONST jointtarget jt46 := [[-9.7034, 38.8568, 25.1861, 0, 25.957, -99.7034], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.90771 s, TCP [409.66, -70.05, 121.25]
    CONST jointtarget jt47 := [[-9.6894, 39.0956, 25.0822, 0, 25.8222, -99.6894], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.92766 s, TCP [409.99, -70, 120.05]
    CONST jointtarget jt48 := [[-9.6888, 39.1055, 25.0779, 0, 25.8166, -99.6888], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]];  ! t = 0.932647 s, TCP [410, -70, 120]
    CONST speeddata sp1 := [31.082, 500, 5000, 1000];
    CONST speeddata sp2 := [93.156, 500, 5000, 1000];
    CONST speeddata sp3 := [154.956, 500, 5000, 1000];
    CONST speeddata sp4 := [216.384, 500, 5000, 1000];
    CONST speeddata sp5 := [277.475, 500, 5000, 1000];
    CONST speeddata sp6 := [338.455, 500, 5000, 1000];
    CONST speeddata sp7 := [341.351, 500, 5000, 1000];
    CONST speeddata sp8 := [280.223, 500, 5000, 1000];
    CONST speeddata sp9 := [227.202, 500, 5000, 1000];
    CONST speeddata sp10 := [203.099, 500, 5000, 1000];
    CONST speeddata sp11 := [242.215, 500, 5000, 1000];
    CONST speeddata sp12 := [286.714, 500, 5000, 1000];
    CONST speeddata sp13 := [243.935, 500, 5000, 1000];
    CONST speeddata sp14 := [280.992, 500, 5000, 1000];
    CONST speeddata sp15 := [357.113, 500, 5000, 1000];
    CONST speeddata sp16 := [436.578, 500, 5000, 1000];
    CONST speeddata sp17 := [519.699, 500, 5000, 1000];
    CONST speeddata sp18 := [611.125, 500, 5000, 1000];
    CONST speeddata sp19 := [587.209, 500, 5000, 1000];
    CONST speeddata sp20 := [521.971, 500, 5000, 1000];
    CONST speeddata sp21 := [448.081, 500, 5000, 1000];
    CONST speeddata sp22 := [370.175, 500, 5000, 1000];
    CONST speeddata sp23 := [320.857, 500, 5000, 1000];
    CONST speeddata sp24 := [416.819, 500, 5000, 1000];
    CONST speeddata sp25 := [510.084, 500, 5000, 1000];
    CONST speeddata sp26 := [563.902, 500, 5000, 1000];
    CONST speeddata sp27 := [471.087, 500, 5000, 1000];
    CONST speeddata sp28 := [389.468, 500, 5000, 1000];
    CONST speeddata sp29 := [299.192, 500, 5000, 1000];
    CONST speeddata sp30 := [198.261, 500, 5000, 1000];
    CONST speeddata sp31 := [116.757, 500, 5000, 1000];
    CONST speeddata sp32 := [153.201, 500, 5000, 1000];
    CONST speeddata sp33 := [228.271, 500, 5000, 1000];
    CONST speeddata sp34 := [301.944, 500, 5000, 1000];
    CONST speeddata sp35 := [373.613, 500, 5000, 1000];
    CONST speeddata sp36 := [442.785, 500, 5000, 1000];
    CONST speeddata sp37 := [485.82, 500, 5000, 1000];
    CONST speeddata sp38 := [412.722, 500, 5000, 1000];
    CONST speeddata sp39 := [337.109, 500, 5000, 1000];
    CONST speeddata sp40 := [263.892, 500, 5000, 1000];
    CONST speeddata sp41 := [192.608, 500, 5000, 1000];
    CONST speeddata sp42 := [123.778, 500, 5000, 1000];
    CONST speeddata sp43 := [86.362, 500, 5000, 1000];
    CONST speeddata sp44 := [138.843, 500, 5000, 1000];
    CONST speeddata sp45 := [220.834, 500, 5000, 1000];
    CONST speeddata sp46 := [146.208, 500, 5000, 1000];
    CONST speeddata sp47 := [62.594, 500, 5000, 1000];
    CONST speeddata sp48 := [10.431, 500, 5000, 1000];

    PROC main()
        MoveAbsJ jt0, v100, fine, esacoGripper;
        MoveAbsJ jt1, sp1\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt2, sp2\T:=0.019949, z1, esacoGripper;
        MoveAbsJ jt3, sp3\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt4, sp4\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt5, sp5\T:=0.019949, z1, esacoGripper;
        MoveAbsJ jt6, sp6\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt7, sp7\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt8, sp8\T:=0.019949, z1, esacoGripper;
        MoveAbsJ jt9, sp9\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt10, sp10\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt11, sp11\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt12, sp12\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt13, sp13\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt14, sp14\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt15, sp15\T:=0.014963, z1, esacoGripper;
        MoveAbsJ jt16, sp16\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt17, sp17\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt18, sp18\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt19, sp19\T:=0.014963, z1, esacoGripper;
        MoveAbsJ jt20, sp20\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt21, sp21\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt22, sp22\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt23, sp23\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt24, sp24\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt25, sp25\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt26, sp26\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt27, sp27\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt28, sp28\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt29, sp29\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt30, sp30\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt31, sp31\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt32, sp32\T:=0.019949, z1, esacoGripper;
        MoveAbsJ jt33, sp33\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt34, sp34\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt35, sp35\T:=0.019949, z1, esacoGripper;
        MoveAbsJ jt36, sp36\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt37, sp37\T:=0.024937, z1, esacoGripper;
        MoveAbsJ jt38, sp38\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt39, sp39\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt40, sp40\T:=0.019949, z1, esacoGripper;
        MoveAbsJ jt41, sp41\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt42, sp42\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt43, sp43\T:=0.014962, z1, esacoGripper;
        MoveAbsJ jt44, sp44\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt45, sp45\T:=0.034911, z1, esacoGripper;
        MoveAbsJ jt46, sp46\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt47, sp47\T:=0.01995, z1, esacoGripper;
        MoveAbsJ jt48, sp48\T:=0.004987, fine, esacoGripper;
    ENDPROC
ENDMODULE
