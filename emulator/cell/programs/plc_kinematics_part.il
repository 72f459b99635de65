; plc_kinematics_part.il: what palletizer_plc_kinematics.il adds to palletizer.il. Not a program
; by itself: `python -m emulator.cell.program_compose` writes palletizer_plc_kinematics.il from
; palletizer.il and the three sections below (tests/emulator/cell/test_program_compose.py checks
; the shipped file is up to date), so the two programs never drift apart.
;
;   @header: the composed program's opening comment, before palletizer.il's own.
;   @move: rungs placed just before palletizer.il's "linked absolute move" section.
;   @subroutines: after FEND, which takes the place of palletizer.il's END.

; @header
; palletizer_plc_kinematics.il: palletizer.il plus the paper's PLC-side kinematics.
; GENERATED from palletizer.il and plc_kinematics_part.il by `python -m emulator.cell.program_compose`;
; edit those two files, not this one.
;
; The paper's architecture (sections 1.2, 2, 3.2): the HMI writes the taught points, the pallet
; pattern and the box number (protocols/contract_plc_kinematics.py: D600-D631, command M18);
; the PLC computes eq. 1, the pulse targets (eqs. 2-9) and the linked frequencies (eqs. 17-18)
; in FX3U single-precision float (DEADD ... DATAN), writes them where palletizer.il's linked move
; reads them (D100-D106, D200-D206) and starts that move. Everything else is palletizer.il.
;

; @move
; ---------- the lease covers this program's commands too (palletizer.il's lease block) ----------
LD M481                 ; a command bit from a non-owner while a lease is held: refused (bit 15)
AND M18
RST M18
SET M45
LD M481
AND M610
RST M610
SET M45
LD M18
OR M610
MOV K0 D54              ; taken: the next command names its sender again

; ---------- box cycle: the PLC runs box D630's point-set path (hmi.path.SEGMENTS) ----------
; cmd_place_box M610 starts it: ten segments P->P1->P2 (grip) ->P1->P->Q2->Q1->Q (release)
; ->Q1->Q2->P, each a cmd_move_point of the block below. D632 segment (1-10), D633 result
; (1 running, 2 done, 3 stopped: a stop, a fault or a refused move, D30 says which; 4 the
; gripper did not answer within 5 s), D634 the cycle's box (D630 as it was at the start),
; D635 cycles started (a client waits for it to change). Internal: M611 running, M612 start
; the segment, M613 its move sent, M614/M615 waiting for grip/release, M616 its move done,
; M617 next segment, M618 its move accepted, M619 abort.
LD M610
AND M611
SET M39                 ; refused: a cycle is running (bit 9)
LD M610
ANI M611
MOV D630 D634           ; the cycle's box: a later write to D630 does not change it
INC D635
MOV K1 D633             ; running
MOV K1 D632             ; segment 1
SET M611
SET M612
LD M610
RST M610
LD M612
MOV D634 D630           ; the cycle's box for cmd_move_point's subroutine
MOV K0 D631             ; segments 4 and 10 end at P
LD M612
LD= D632 K1
OR= D632 K3
ANB
MOV K1 D631             ; 1 and 3: P1
LD M612
AND= D632 K2
MOV K2 D631             ; 2: P2
LD M612
LD= D632 K5
OR= D632 K9
ANB
MOV K3 D631             ; 5 and 9: Q2
LD M612
LD= D632 K6
OR= D632 K8
ANB
MOV K4 D631             ; 6 and 8: Q1
LD M612
AND= D632 K7
MOV K5 D631             ; 7: Q
LD M612
SET M18                 ; the segment's move (the block below computes it this scan)
SET M613
RST M618
RST M612
LD M613
LD M17
OR M22
ANB
SET M618                ; accepted (M17 this scan, M22 from the next)
LD M613
AND M618
ANI M17
ANI M22
AND M23
SET M616                ; the move is done: every drive in position
RST M613
LD M616
AND= D632 K2
SET M12                 ; grip at P2
SET M614
LD M616
AND= D632 K7
SET M13                 ; release at Q (the gripper block counts the box in D500)
SET M615
LD M616
ANI M614
ANI M615
SET M617
LD M616
RST M616
LD M614
AND M25
RST M614
SET M617                ; gripped (sensor)
LD M615
ANI M25
ANI M13
RST M615
SET M617                ; released (sensor)
LD M614
OR M615
OUT T20 K50             ; 5 s for the gripper (100 ms timer)
LD M617
INC D632
SET M612
RST M617
LD M612
AND> D632 K10
MOV K2 D633             ; all ten segments done
RST M611
RST M612
LD M611
AND M53
SET M619                ; a stop command or an alarm that stops motion
LD M611
AND M613
ANI M618
ANI M18
ANI M11
ANI M17
ANI M22
SET M619                ; the segment's move was taken but not accepted: refused
LD M619
MOV K3 D633
LD M611
AND T20
MOV K4 D633             ; the gripper did not answer
SET M619
LD M619
RST M611
ZRST M612 M619

; ---------- PLC-side kinematics (palletizer_plc_kinematics.il): point -> targets + frequencies ----------
LD M18
ANI M17
ANI M22
RST M41                 ; a new point clears the last one's refusal
CALL P20                ; D630 box, D631 point -> D100-D106 targets, D200-D206 frequencies
LD M8067
SET M41                 ; operation error (e.g. a point outside DASIN's domain): out of range (bit 11)
RST M8067
RST M8004
LD M18
ANI M17
ANI M22
ANI M41
SET M11                 ; then the linked move of the register contract, as if the HMI had
LD M18                  ; written the targets and frequencies itself
RST M18

; @subroutines

; ======================================================================================
; Subroutines. Floats are FX3U singles in D pairs. Cell constants (cellspec/data/cell.toml):
; R = 700, R_x = 120, R_z = 250, R_xy = 400 mm; x_div = 500 pls/mm, y_div = 79577.47,
; z_div = 127323.95, w_div = 47746.48 pls/rad; P1 z = -250, Q1 z = -250 mm, clearance 150 mm;
; f_max = 100000 Hz, f_min = 10 Hz.
; ======================================================================================

; ---------- P20: the chosen point of the chosen box ----------
P20
LD M8000
SUB D630 K1 D700        ; k = n - 1 (eq. 1)
MUL D620 D621 D702      ; boxes per layer = rows x columns
DIV D700 D620 D704      ; D705 = k % rows = row
DIV D700 D702 D706      ; D706 = k / per layer = layer, D707 = k % per layer
DIV D707 D620 D708      ; D708 = column
MUL D702 D622 D816      ; boxes on the pallet (rows x columns x layers)
LD< D630 K1
OR> D630 D816
SET M41                 ; a box number outside the pattern: out of range (bit 11), no move
LD M8000
FLT D705 D710           ; row
FLT D708 D712           ; column
FLT D706 D714           ; layer
DMOV D600 D640          ; start P: pulses -> distance
DMOV D602 D642
DMOV D604 D644
CALL P10
DEMOV D654 D756         ; P's z_d (Q2 is at the start height)
DMOV D606 D640          ; pick P2
DMOV D608 D642
DMOV D610 D644
CALL P10
DEMOV D650 D750         ; P2's x_d, y_d (P1 is above P2)
DEMOV D652 D752
DMOV D612 D640          ; box #1's Q
DMOV D614 D642
DMOV D616 D644
CALL P10
DEMUL D712 D624 D716    ; eq. 1: x_n = x_1 - column * l_x
DESUB D650 D716 D720
DEMUL D710 D626 D716    ;        y_n = y_1 - row * l_y
DESUB D652 D716 D722
DEMUL D714 D628 D716    ;        z_n = z_1 + layer * l_z
DEADD D654 D716 D724
DEADD D724 E150 D726    ; Q1: max(-250, z_n + clearance)
DEMOV E-250 D728
DECMP D726 D728 M720
LD M720
DEMOV D726 D728
LD= D631 K1             ; P1 = (P2 x, P2 y, -250)
DEMOV D750 D660
DEMOV D752 D662
DEMOV E-250 D664
LD>= D631 K3            ; Q2, Q1, Q share x_n, y_n
DEMOV D720 D660
DEMOV D722 D662
LD= D631 K3             ; Q2 at the start height
DEMOV D756 D664
LD= D631 K4
DEMOV D728 D664
LD= D631 K5
DEMOV D724 D664
LD= D631 K1
OR>= D631 K3
CALL P11                ; eqs. 2-9: distance -> rounded pulses D670-D674
LD= D631 K0             ; P and P2 are taught: kept as taught (as the HMI's plan does)
DMOV D600 D670
DMOV D602 D672
DMOV D604 D674
LD= D631 K2
DMOV D606 D670
DMOV D608 D672
DMOV D610 D674
LD= D631 K5
AND= D630 K1            ; box #1's Q is the taught one
DMOV D612 D670
DMOV D614 D672
DMOV D616 D674
LD M8000
DFLT D672 D680          ; w = -(y_pls / y_div) * w_div, from the rounded y
DEDIV D680 E79577.47154594767 D680
DEMUL D680 E47746.482927568606 D680
DESUB K0 D680 D680
CALL P12
DMOV D682 D676
CALL P13                ; eqs. 17-18 from the current values
SRET

; ---------- P10: taught pulses D640/D642/D644 -> distance D650/D652/D654 (eqs. 10-16) ----------
P10
LD M8000
DFLT D644 D730
DEDIV D730 E127323.95447351628 D730   ; theta1 = z_pls / z_div (eq. 10)
DSIN D730 D732
DEMUL D732 E700 D732
DESUB D732 E250 D654    ; z_d = R sin theta1 - R_z (eq. 11)
DFLT D642 D734
DEDIV D734 E79577.47154594767 D734    ; theta2 = y_pls / y_div (eq. 12)
DFLT D640 D736
DEDIV D736 E500 D736    ; x_dis = x_pls / x_div
DCOS D730 D738
DEMUL D738 E700 D738
DEADD D736 E120 D740    ; rho = x_dis + R_x + R cos theta1 + R_xy
DEADD D740 D738 D740
DEADD D740 E400 D740
DCOS D734 D742
DEMUL D740 D742 D742
DESUB D742 E400 D650    ; x_d = rho cos theta2 - R_xy (eq. 16)
DEADD D650 E400 D744
DTAN D734 D746
DEMUL D746 D744 D652    ; y_d = tan theta2 (x_d + R_xy) (eq. 13)
SRET

; ---------- P11: distance D660/D662/D664 -> rounded pulses D670/D672/D674 (eqs. 2-9) ----------
P11
LD M8000
DEADD D664 E250 D730
DEDIV D730 E700 D730    ; sin theta1 = (z_d + R_z) / R (eqs. 3-4)
DASIN D730 D732         ; theta1 (an operation error outside -1..1: unreachable)
DEADD D660 E400 D734    ; u = x_d + R_xy
DCOS D732 D736
DEMUL D736 E700 D736
DESUB D660 E120 D738
DESUB D738 D736 D738    ; x_z = x_d - R_x - R cos theta1 (eq. 5)
DEMUL D734 D734 D740
DEMUL D662 D662 D742
DEADD D740 D742 D740
DSQR D740 D740
DESUB D740 D734 D740    ; x_y = sqrt(u^2 + y_d^2) - u (eq. 6)
DEDIV D662 D734 D742
DATAN D742 D744         ; theta2 = atan(y_d / u) (eq. 7)
DEADD D738 D740 D746    ; x_dis = x_z + x_y (eq. 8)
DEMUL D746 E500 D680    ; eq. 9
CALL P12
DMOV D682 D670
LD M8000
DEMUL D744 E79577.47154594767 D680
CALL P12
DMOV D682 D672
LD M8000
DEMUL D732 E127323.95447351628 D680
CALL P12
DMOV D682 D674
SRET

; ---------- P12: D680 -> D682, nearest whole pulse, halves away from zero ----------
P12
LD M8000
DECMP D680 K0 M700      ; M702: negative
LDI M702
DEADD D680 E0.5 D684
LD M702
DESUB D680 E0.5 D684
LD M8000
DINT D684 D682          ; INT discards the fraction
SRET

; ---------- P13: linked frequencies (eqs. 17-18) from the current values D110-D116 ----------
P13
LD M8000
DMOV D670 D100          ; targets of the register contract
DMOV D672 D102
DMOV D674 D104
DMOV D676 D106
DSUB D670 D110 D760     ; |delta| per axis
DSUB D672 D112 D762
DSUB D674 D114 D764
DSUB D676 D116 D766
LDD< D760 K0
DNEG D760
LDD< D762 K0
DNEG D762
LDD< D764 K0
DNEG D764
LDD< D766 K0
DNEG D766
LD M8000
DMOV D760 D778          ; lead = max |delta|
LDD> D762 D778
DMOV D762 D778
LDD> D764 D778
DMOV D764 D778
LDD> D766 D778
DMOV D766 D778
LD M8000
DFLT D778 D782
DEDIV D782 E100000 D780 ; t = lead / f_max (eq. 17)
DMOV D760 D790
CALL P14
DMOV D792 D200
LD M8000
DMOV D762 D790
CALL P14
DMOV D792 D202
LD M8000
DMOV D764 D790
CALL P14
DMOV D792 D204
LD M8000
DMOV D766 D790
CALL P14
DMOV D792 D206
SRET

; ---------- P14: |delta| D790, lead D778, t D780 -> whole Hz D792 (eq. 18) ----------
; 0 for an axis that does not move; else of floor/ceil of |delta| / t the one whose arrival
; time is nearer t (a tie: the higher), at least f_min, as hmi.linkage does.
P14
LD M8000
DMOV K0 D792
LDD= D790 K0
CJ P15
LD M8000
DFLT D790 D794
DEDIV D794 D782 D798
DEMUL D798 E100000 D798 ; exact = |delta| / lead * f_max
DMOV K10 D792
DECMP D798 E10 M730     ; M732: below f_min
LD M732
CJ P15
LD M8000
DINT D798 D800          ; floor
DMOV D800 D802
DINC D802               ; ceiling candidate
DFLT D800 D804
DFLT D802 D806
DEDIV D794 D804 D808
DESUB D808 D780 D808    ; late by (floor)
DEDIV D794 D806 D810
DESUB D780 D810 D810    ; early by (ceiling)
DMOV D802 D792
DECMP D808 D810 M733    ; M735: floor nearer
DECMP D804 D798 M736    ; M737: exact is whole
LD M735
OR M737
DMOV D800 D792
P15
SRET
